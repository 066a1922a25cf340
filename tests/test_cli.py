import json

import imageio.v2 as imageio
import pytest
import torch

from csac_arm.cli import main


@pytest.mark.slow
def test_oracle_command_writes_video_and_metrics(tmp_path, capsys):
    video, metrics = tmp_path / "valve.mp4", tmp_path / "valve.json"
    assert main(["oracle", "--task", "turn-valve", "--episodes", "2", "--video", str(video),
                 "--video-episodes", "1", "--json", str(metrics)]) == 0
    out = capsys.readouterr().out
    assert "| turn-valve | 2 |" in out and "success" in out
    res = json.loads(metrics.read_text())
    assert res["episodes"] == 2 and len(res["rows"]) == 2 and 0 <= res["success_rate"] <= 1
    frames = imageio.mimread(video)
    assert len(frames) == res["rows"][0]["steps"]
    assert frames[0].shape == (240, 320 + 256, 3)


@pytest.mark.slow
def test_demo_writes_all_outputs(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "--episodes", "1"]) == 0
    for name in ("open-door.mp4", "open-drawer.mp4", "turn-valve.mp4", "open-door-points.mp4",
                 "open-drawer-points.mp4", "turn-valve-points.mp4", "demo_metrics.json", "demo_table.md",
                 "demo_metrics.png"):
        assert (tmp_path / name).stat().st_size > 0
    assert "open-drawer" in capsys.readouterr().out


def test_cli_reports_bad_input(capsys):
    with pytest.raises(SystemExit):
        main(["oracle", "--task", "open-window"])
    assert main(["oracle", "--task", "open-door", "--episodes", "0"]) == 2
    assert "episodes must be positive" in capsys.readouterr().err


def test_threads_option_sets_torch_threads(capsys):
    import torch

    before = torch.get_num_threads()
    try:
        assert main(["--threads", "1", "oracle", "--task", "open-door", "--episodes", "0"]) == 2
        assert torch.get_num_threads() == 1
        assert main(["--threads", "0", "oracle", "--task", "open-door"]) == 2
        assert "--threads must be at least 1" in capsys.readouterr().err
    finally:
        torch.set_num_threads(before)


def test_evaluate_names_its_default_output_by_every_condition():
    from csac_arm.cli import default_eval_path
    from csac_arm.perception.perturb import CameraPerturbation
    from csac_arm.rl.export import POLICIES_DIR

    plain = CameraPerturbation()
    run = default_eval_path("runs/x/seed0", "test", (), plain, False)
    assert run == "runs/x/seed0-eval-test.json"  # beside a run folder, as before
    paths = {run,
             default_eval_path("runs/x/seed0", "test", ("a/cabinet.json",), plain, False),
             default_eval_path("runs/x/seed0", "test", (), CameraPerturbation(depth_noise=0.01), False),
             default_eval_path("runs/x/seed0", "test", (), CameraPerturbation(mask_erosion=2), False),
             default_eval_path("runs/x/seed0", "test", (), plain, True)}
    assert len(paths) == 5, "one condition's result must not overwrite another's"
    shipped = default_eval_path(str(POLICIES_DIR / "open-door.pt"), "test", (), plain, False)
    assert shipped == "runs/eval/open-door-eval-test.json"  # not into the installed package


def test_train_takes_the_point_runs_fast_options(tmp_path):
    """--encoder-precision, --encoder-grad-rows and --no-target-encoder reach the run's saved
    AgentConfig; an end-to-end PointNet run (PointPendulum-v1: Pendulum seen as a point cloud)
    trains with them."""
    run = tmp_path / "run"
    assert main(["train", "--task", "csac_arm.rl.toy:PointPendulum-v1", "--obs", "points-gt", "--method", "sac",
                 "--steps", "300", "--start-steps", "260", "--update-after", "260", "--eval-every", "0",
                 "--encoder-precision", "bf16", "--encoder-grad-rows", "32", "--no-target-encoder",
                 "--out", str(run)]) == 0
    agent = json.loads((run / "config.json").read_text())["config"]["agent"]
    assert (agent["encoder"], agent["encoder_precision"], agent["encoder_grad_rows"], agent["target_encoder"]) == \
        ("shared", "bf16", 32, False)
    ckpt = torch.load(run / "checkpoint.pt", weights_only=False)
    assert ckpt["agent"]["encoder"] is not None and ckpt["agent"]["encoder_target"] is None
