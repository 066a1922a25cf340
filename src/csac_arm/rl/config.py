"""Typed configuration of a training run: the algorithm (``AgentConfig``) and the run
(``TrainConfig``). Rules that follow from other fields are resolved here, once, so that
the CLI, the experiment grid and the tests build the same run from the same fields:

- point-cloud observations ('points', 'points-gt') train a PointNet end to end
  (``encoder='shared'``); ``encoder='auto'`` picks it, an explicit 'none' is an error
  (the agent would silently train on proprioception alone);
- demonstration-seeded runs start acting and updating at once (``start_steps`` and
  ``update_after`` default to 0 with ``demos``, else 2000 and 1000);
- the theta schedule defaults to the paper's, at its env steps or, with
  ``budget_in_fractions``, at the same fractions of the run.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from ..common.precision import resolve_precision
from ..envs.objects import SPLITS

METHODS = ("sac", "sac-penalty", "csac")
"""The three algorithms: SAC, SAC with the energy penalty in the reward, constrained SAC."""
COST_ESTIMATES = ("batch", "episodes", "critic", "deterministic")
COST_ACTIONS = ("sampled", "mean")
"""Which action the cost critic values and the actor's cost term reads (AgentConfig.cost_action)."""
BUDGET_UNITS = ("step", "horizon")
OBS_KINDS = ("state", "points-gt", "points", "points-gt-frozen", "points-frozen")
"""Observations of a run: privileged state, or part point clouds (ground-truth or learned
masks), raw or as the frozen pretrained PointNet's feature."""
POINT_OBS = ("points-gt", "points")
"""Observation kinds whose replay holds the point cloud itself (an encoder is trained)."""

VALIDATION_SEED = 50_000
"""First episode seed of validation episodes: objects freshly sampled ('sample' split, never
a held-out test id). Models are selected on these, never on the test episodes reported."""
TRAIN_SPLITS = tuple(s for s in SPLITS if s != "test")
"""Object splits a run may train on (never the held-out 'test')."""

PAPER_BUDGET = ((0, 0.060), (3e5, 0.055), (6e5, 0.050), (1e6, 0.045))
"""The paper's theta schedule (Section 5.4): (env step, per-step budget) pairs."""
PAPER_BUDGET_FRACTIONS = ((0, 0.060), (0.25, 0.055), (0.5, 0.050), (0.83, 0.045))
"""The same steps as fractions of the paper's ~1.2e6-step run (two decimals)."""


@dataclass(frozen=True)
class AgentConfig:
    """Hyperparameters (paper Table 3 where it gives them)."""

    method: str = "csac"
    """'sac', 'sac-penalty' (reward r - penalty_weight * c) or 'csac' (constrained)."""
    gamma: float = 0.99
    """Discount factor."""
    tau: float = 0.005
    """Polyak coefficient of the target critics (Eq. 27)."""
    actor_lr: float = 4e-4
    """Policy learning rate."""
    critic_lr: float = 4e-4
    """Value learning rate (reward and cost critics)."""
    alpha_lr: float = 4e-4
    """Temperature learning rate."""
    init_alpha: float = 0.2
    """Initial entropy temperature."""
    target_entropy: float | None = None
    """Target entropy of the temperature loss; None: -|A|."""
    hidden: tuple[int, ...] = (256, 256)
    """Hidden widths of actor and critics."""
    layer_norm: bool = True
    """Layer normalisation in actor and critics."""
    penalty_weight: float = 1.0
    """'sac-penalty': weight w of the cost subtracted from the reward."""
    bc_weight: float = 0.0
    """Weight of a behaviour-cloning term on the demonstration rows of each batch in the
    actor loss (TD3+BC, Fujimoto & Gu 2021); the RL part is then divided by the batch's
    mean |Q_r| so that the weight does not depend on the reward scale. 0: plain Eq. 25."""
    multiplier: str = "dual"
    """'dual' (Eq. 26) or 'pid' (PID Lagrangian)."""
    lambda_init: float = 1.0
    """lambda_0."""
    lambda_lr: float = 1e-3
    """eta of Eq. 26."""
    lambda_max: float | None = None
    """Upper bound of lambda (projected dual ascent onto [0, lambda_max]); None: the paper's
    unbounded multiplier. Under a budget the policy cannot meet while succeeding, an
    unbounded lambda grows until the energy term outweighs the task (measured:
    results/cpu-scratch-long, lambda 30-92 and success falling from its peak); a bound
    keeps the constraint pressing without letting it erase the reward."""
    pid_gains: tuple[float, float, float] = (0.05, 1e-3, 0.01)
    """(Kp, Ki, Kd) of the PID Lagrangian."""
    budget: tuple[tuple[float, float], ...] | None = None
    """Piecewise-constant theta schedule: (start, theta) pairs, per-step cost units; None:
    the paper's (``PAPER_BUDGET``, or ``PAPER_BUDGET_FRACTIONS`` with budget_in_fractions)."""
    budget_unit: str = "step"
    """What theta and J_c_hat count, for the episode-based estimates ('episodes',
    'deterministic'): 'step', an episode's cost per executed step (the paper's units);
    'horizon', its cost over the env's whole horizon (max_steps), the steps after success
    counted at zero cost: the absorbing success state that the reward's success term pays
    for, so that theta bounds the episode's energy. Per executed step, speed raises the cost
    (on a path of length L done in time T the energy integral of qdot^2 is L^2 / T, its rate
    L^2 / T^2), so a 'step' budget taxes finishing early while the critics reward it."""
    budget_in_fractions: bool = False
    """The schedule's starts are fractions of the run's length instead of env steps."""
    cost_estimate: str = "batch"
    """J_c_hat of Eq. 26, in per-step cost units like theta:
    'batch'       mean per-step cost c of the minibatch (the paper's Algorithm 1);
    'episodes'    mean per-step cost of the recent training episodes (OmniSafe style);
    'critic'        (1 - gamma) * mean Q_c(s, a ~ pi(s)): the discounted cost-to-go of the
                    sampled (training) policy in per-step units (of the mean action's
                    policy with cost_action 'mean');
    'deterministic' mean per-step cost of the recent training episodes that acted with the
                    policy's mean action (``TrainConfig.deterministic_every``): the cost of
                    the policy that is evaluated and deployed, without the exploration
                    noise's energy (which otherwise keeps lambda rising)."""
    cost_action: str = "sampled"
    """The action the cost side of Eq. 25 reads: 'sampled', a ~ pi(s) in the actor loss and
    a' ~ pi(s') in the cost critic's target (Eqs. 22, 25 as written); 'mean', the policy's mean
    action mu(s) in both, so that Q_c values the deterministic policy that is deployed and
    measured (cost_estimate 'deterministic'). Why: the energy grows with the action's square,
    so under 'sampled' lambda Q_c also taxes the exploration noise; at a large lambda the
    actor shrinks its spread, the temperature climbs to restore the target entropy, and the
    entropy bonus swamps the reward (results/cpu-scratch-horizon: lambda 300, alpha 0.3 -> 7,
    validation success 100 -> 5-45 %). With 'mean' the spread sees only the reward and the
    entropy. The reward side stays Eq. 21/25's soft, sampled one."""
    cost_smoothing: float = 0.0
    """With cost_action 'mean': std of a fixed Gaussian noise (clipped at 2.5 std, in the
    [-1, 1] action units) added to mu(s) where the cost critic is read, in the actor's cost
    term and in the cost target (TD3's target policy smoothing, Fujimoto et al. 2018). Why:
    the actor minimises lambda Q_c at a single action, so at a large lambda it steers mu into
    the cost critic's errors, whose targets then read the same errors back: on the valve the
    cost critic's loss rose from 0.06 to 15 and the policy collapsed once lambda passed ~40
    (results/cpu-scratch-horizon-lr). Unlike 'sampled', the noise does not follow the policy's
    own spread, so lambda cannot shrink that spread (the charge for the noise is a constant).
    0: off."""
    encoder: str = "auto"
    """Point clouds: 'shared' trains a PointNet by the critic loss (end-to-end; the actor
    reads its features detached); 'none' for flat observations (state, or the frozen
    encoder's feature from the observation wrapper); 'auto' picks by the observation."""
    point_centroids: bool = False
    """Point clouds: the PointNet's feature also carries each part class's centroid in the
    tool frame (``perception.pointnet.PointNet``): the handle's offset from the tool, which a
    grasp needs to about a centimetre and a max pool blurs (results/distill, drawer)."""
    encoder_precision: str = "fp32"
    """Point clouds: the number format of the PointNet's passes inside the update. 'bf16':
    bfloat16 autocast of the encoder, its feature going on in float32; 'fp32': as
    ``precision``; 'auto': bf16 on a CPU with native bfloat16. The critics and actor follow
    ``precision``. Why apart: the encoder holds most of a point run's FLOPs (256 clouds x 160
    points per pass), and the heads are where bf16 cost the state runs learning; the bf16
    encoder learned the float32 curve (results/pilots/point-fast)."""
    encoder_grad_rows: int | None = None
    """Point clouds: how many rows of each batch carry the critic loss's gradient into the
    PointNet (a random subset; the others' features are computed without a graph). Every
    row's feature, loss and head gradient are those of the full batch; the encoder's gradient
    is the subset's, scaled by B / rows: an unbiased estimate of the full batch's. None: every
    row (the paper's end-to-end update)."""
    target_encoder: bool = True
    """Point clouds: a Polyak-averaged target PointNet reads s' for the critic target (as the
    critic ensemble's own targets do). False: the online PointNet's feature of s' (no graph)
    serves both the target critic and the actor's a' ~ pi(s'), as in DrQ-v2 (Yarats et al.
    2021), one pass of the encoder per update fewer."""
    encoder_freeze_step: int | None = None
    """Point clouds: from the first update at or after this env step the PointNet is frozen
    and each stored cloud's feature is computed once and kept in the replay buffer (SEER,
    Chen et al. 2021: stored embeddings). The heads then train on stored features at about a
    state run's cost per update; the target PointNet takes the online one's weights. None:
    trained end to end for the whole run (the paper's)."""
    device: str = "cpu"
    """'cpu' or 'cuda' (when available)."""
    precision: str = "fp32"
    """Of the updates' hidden layers: 'fp32' or 'bf16' (bfloat16 autocast; the output layers
    and every loss stay float32, the weights and Adam's state are float32). 'auto': bf16 on
    a CPU with AMX or AVX-512 bfloat16 instructions, else fp32. Acting is float32 always.
    float32 by default: bf16 runs about twice the env steps per second on such a CPU but
    learned worse from scratch, the same wide-door seeds reaching a higher multiplier and a
    lower validated success (results/cpu-scratch-wide/door-confirm/README.md); a 6k-step
    demo-seeded pilot had shown no difference (results/pilots/precision/)."""
    compile: bool | None = None
    """torch.compile (inductor) of the networks' forward passes inside the update (fuses the
    casts, layer norms and activations around the matmuls; about 30 s of compiling at the
    start of a process). None: on for runs of at least COMPILE_MIN_STEPS env steps (the
    TrainConfig resolves it), off for an Agent made by hand."""

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"unknown method {self.method!r}; known: {METHODS}")
        if self.cost_estimate not in COST_ESTIMATES:
            raise ValueError(f"unknown cost_estimate {self.cost_estimate!r}; known: {COST_ESTIMATES}")
        if self.cost_action not in COST_ACTIONS:
            raise ValueError(f"unknown cost_action {self.cost_action!r}; known: {COST_ACTIONS}")
        if self.cost_smoothing < 0 or (self.cost_smoothing > 0 and self.cost_action != "mean"):
            raise ValueError(f"cost_smoothing must be >= 0 and needs cost_action 'mean' (the sampled action is "
                             f"already noisy), got {self.cost_smoothing} with {self.cost_action!r}")
        if self.budget_unit not in BUDGET_UNITS:
            raise ValueError(f"unknown budget_unit {self.budget_unit!r}; known: {BUDGET_UNITS}")
        if self.budget_unit == "horizon" and self.cost_estimate not in ("episodes", "deterministic"):
            raise ValueError(f"budget_unit 'horizon' counts whole episodes: it needs cost_estimate 'episodes' or "
                             f"'deterministic', not {self.cost_estimate!r}")
        if self.multiplier not in ("dual", "pid"):
            raise ValueError(f"unknown multiplier {self.multiplier!r}; known: dual, pid")
        if self.encoder not in ("auto", "none", "shared"):
            raise ValueError(f"unknown encoder {self.encoder!r}; known: auto, none, shared")
        if self.encoder_grad_rows is not None and self.encoder_grad_rows < 1:
            raise ValueError(f"encoder_grad_rows must be None (every row) or >= 1, got {self.encoder_grad_rows}")
        if self.encoder_freeze_step is not None and self.encoder_freeze_step < 0:
            raise ValueError(f"encoder_freeze_step must be None (never) or an env step >= 0, got {self.encoder_freeze_step}")
        if self.lambda_init < 0 or (self.lambda_max is not None and self.lambda_max < self.lambda_init):
            raise ValueError(f"need lambda_max >= lambda_init >= 0, got {self.lambda_max}, {self.lambda_init}")
        if not 0 < self.gamma < 1 or not 0 < self.tau <= 1:
            raise ValueError(f"need 0 < gamma < 1 and 0 < tau <= 1, got gamma={self.gamma}, tau={self.tau}")
        # derived: the machine's fast path, recorded resolved in the run's config
        object.__setattr__(self, "precision", resolve_precision(self.precision, self.device))
        object.__setattr__(self, "encoder_precision", resolve_precision(self.encoder_precision, self.device))
        if self.budget is None:  # derived: the paper's schedule in the run's units
            object.__setattr__(self, "budget", PAPER_BUDGET_FRACTIONS if self.budget_in_fractions else PAPER_BUDGET)

    def for_points(self, has_points: bool) -> "AgentConfig":
        """This config with encoder 'auto' resolved for observations with (or without) a
        point cloud; an encoder that cannot fit them is an error."""
        if self.point_centroids and not has_points:
            raise ValueError("point_centroids needs point-cloud observations read by the agent's own PointNet "
                             "(obs 'points' or 'points-gt')")
        point_only = dict(encoder_precision=("fp32", self.precision), encoder_grad_rows=(None,),
                          target_encoder=(True,), encoder_freeze_step=(None,))
        set_ = [k for k, ok in point_only.items() if getattr(self, k) not in ok]
        if set_ and not has_points:
            raise ValueError(f"{', '.join(set_)} act on the agent's own PointNet: they need point-cloud observations "
                             "(obs 'points' or 'points-gt', without an estimator)")
        if self.encoder == "auto":
            return replace(self, encoder="shared" if has_points else "none")
        if has_points and self.encoder == "none":
            raise ValueError("point-cloud observations need encoder 'shared' (or 'auto'): with 'none' the agent "
                             "would ignore the points and train on proprioception alone")
        if not has_points and self.encoder == "shared":
            raise ValueError("encoder 'shared' needs point-cloud observations (obs 'points' or 'points-gt')")
        return self


COMPILE_MIN_STEPS = 20_000  # runs this long repay the compile time many times over


@dataclass(frozen=True)
class TrainConfig:
    """One training run."""

    task: str = "open-door"
    """Task short name ('open-door', 'open-drawer', 'turn-valve') or a Gymnasium id."""
    obs: str = "state"
    """'state' (privileged), 'points-gt' (part points from ground-truth masks), 'points'
    (learned segmenter with uncertainty); '-frozen' variants feed the pretrained PointNet
    feature instead of the points (the replay stores 128 numbers, not the cloud)."""
    obs_version: int = 2
    """The env's observation content (``envs.OBS_VERSIONS``): 2 adds qvel, the servo
    targets' lead and the tool-to-target vector to version 1's; 3 adds the grasp depths
    (``envs.scene.grasp_depths``; a camera student of a version-3 teacher estimates them too).
    Runs saved before the field existed read as 1, so that their policies are shown what
    they were trained on."""
    sampler: str = "fcua"
    """Point observations: the part point sampler, a name of ``perception.sampling.
    SAMPLER_VARIANTS`` (the paper's 'fcua', its two ablations, 'random', 'fps', 'uniform')."""
    command: bool = False
    """Point observations: the operator's command naming the target among alike parts
    (``perception.wrapper.target_command``: a drawer's index from the bottom and the
    cabinet's drawer count, one-hot). A state policy is told the target by its target point;
    a camera sees two or three alike handles and nothing that says which to pull."""
    segmenter: str = ""
    """Learned-mask point observations ('points', 'points-frozen'): the segmenter's weights,
    a file or the name of one in ``perception/weights/``; '' the shipped segmenter.pt. A
    policy is evaluated with the segmenter it was trained with."""
    estimator: str = ""
    """An estimated-state policy file (``csac-arm distill --predict state``) whose frozen
    task-state estimator stands in for the simulator's task state: the env is the camera's
    (obs 'points' or 'points-gt', as the file's own), and the agent observes the state
    observation with the camera's estimate as its 'task' entry (``csac-arm finetune``: RL on
    the composite policy's own inputs). '': the observation is what obs says."""
    target_noise: float = 0.0
    """obs 'state': per-coordinate std (m) of a per-episode bias on the target point the
    agent reads in training and periodic evaluation (``rl.target_noise``: at the handle, twice
    that 30 cm away), so that the policy tolerates a camera's estimate of it. 0: the true
    target. Every periodic evaluation draws the same biases; the checkpoint keeps the training
    envs' stream (an exact resume). ``csac-arm evaluate`` shows a policy the true state."""
    control_mode: str = "joint_delta"
    """'joint_delta' (the paper's) or 'ee_delta'."""
    steps: int = 100_000
    """Environment steps."""
    seed: int = 0
    """Seed of everything in the run."""
    start_steps: int | None = None
    """Uniform random actions before the policy acts; None: 0 with demos, else 2000."""
    update_after: int | None = None
    """Environment steps before the first update; None: 0 with demos, else 1000."""
    updates_per_step: int = 1
    """Gradient updates per environment step (update-to-data ratio)."""
    deterministic_every: int | None = None
    """Every this many training episodes (per env) one acts with the policy's mean action
    (its per-step cost feeds cost_estimate 'deterministic'; its data is replayed as any
    other); 0: never; None: 4 with cost_estimate 'deterministic', else 0."""
    actor_update_after: int = 0
    """Environment steps of critic-only updates (actor, temperature and multiplier held)
    before the actor follows the critics: a warm-started actor is not moved by critics
    that have not yet seen its own online data."""
    num_envs: int = 1
    """Environments collected from at once (one batched policy pass per step of all of them;
    updates stay updates_per_step per env step). With more than 1, a resumed run restarts the
    episodes that were in progress at the checkpoint (1: exact resume)."""
    batch_size: int = 256
    """Minibatch size."""
    buffer_size: int = 100_000
    """Replay capacity (transitions)."""
    eval_every: int = 10_000
    """Evaluate on held-out objects every this many steps (at the next episode end); 0: never."""
    eval_episodes: int = 10
    """Episodes per evaluation."""
    eval_seed: int = 10_000
    """Seed of the first episode of every periodic evaluation: the same episodes each time,
    so that the learning curve shows the policy's change, not the draw of objects."""
    train_split: str = "train"
    """Object split of the training env: 'train' (the 4 fixed training instances per task),
    'sample' (a fresh procedural instance every episode, never a held-out id),
    'sample-wide' (the same from the generator's wide ranges), 'sample-wider' (the wide
    ranges plus bars without posts, square bars and bare drawer fronts, door levers and stiff
    hinges), 'sample-wide-close' (the wide ranges with half the handles 1.2-2.5 cm off their
    face) or 'sample-wider-low' (the wider ones with door handles down to 12 cm above the
    table); README "Objects"."""
    eval_split: str = "test"
    """Object split of the evaluation env."""
    keep_best: bool = False
    """Also keep the policy of the best periodic evaluation (highest success, then lowest
    energy) as best.pt in the run folder (a policy file: ``csac-arm evaluate --checkpoint``,
    ``ship_policies``). Model selection, so it needs validation episodes: eval_split the run's
    ``val_split`` (never the held-out test ids), and eval_every > 0."""
    confirm_episodes: int = 0
    """keep_best's second look: a periodic evaluation that beats best.pt's score is measured
    again on this many further validation episodes (seeds from ``confirm_seed``, the same
    each time), and best.pt keeps the policy with the best success, then energy, over both
    sets together. The best of many 20-episode evaluations is mostly their luck
    (results/cpu-scratch-wide/door-s2: 0.95 periodic, 62-70 % on 60 validation episodes).
    0: select on the periodic evaluations alone."""
    confirm_seed: int = 30_000
    """Seed of the first confirmation episode: apart from the periodic ones (``eval_seed``),
    the grid's validation (``VALIDATION_SEED``) and the test seeds."""
    objects: tuple[str, ...] = ()
    """Custom object files (JSON, README "Bring your own object"): the run trains and
    evaluates on these instead of the procedural objects of the splits."""
    checkpoint_every: int = 5_000
    """Checkpoint at the first episode end after every this many steps."""
    snapshot_every: int = 0
    """Also keep the checkpoint written first after every this many steps, as
    ``checkpoint-<step>.pt`` (and ``best-<step>.pt``, best.pt as it was then), so a variant that
    changes the run only from some step on (a later budget, another multiplier) forks from there
    (``scripts/fork_run.py``) instead of retraining the steps it shares. A multiple of
    ``checkpoint_every``; with the replay buffer a state run's snapshot is ~70 MB at 200k steps.
    0: none. It does not change the run, so a run resumes under another value."""
    save_buffer: bool = True
    """Keep the replay buffer in the checkpoint (exact resume; larger file)."""
    demos: str | None = None
    """Demonstration file (`csac-arm demos`): minibatches are drawn demo_fraction from it."""
    demo_fraction: float = 0.5
    """Share of each minibatch drawn from the demonstrations (symmetric sampling: 0.5)."""
    bc_steps: int = 0
    """Behaviour-cloning warm start of the actor on the demonstrations (gradient steps,
    maximum likelihood: the policy's spread is fitted as well as its mean)."""
    bc_lr: float = 4e-4
    """Learning rate of the BC warm start (its own: a run may give the RL actor a smaller one)."""
    init_policy: str | None = None
    """A policy file (`csac-arm dagger`, `csac-arm export --policy`) whose actor starts the
    run: loaded before any BC warm start or critic warm-up."""
    init_critics: bool = False
    """With init_policy a run's checkpoint.pt: also start from its critics (and their
    targets), temperature and multiplier value, so that fine-tuning a finished run's actor
    follows the values that trained it instead of a random critic (the optimisers start
    afresh)."""
    critic_warmup: int = 0
    """After the BC warm start, critic-only updates on demonstration batches (the actor,
    temperature and multiplier held), so that the first actor updates follow a critic
    that already values the cloned policy instead of a random one."""
    agent: AgentConfig = field(default_factory=AgentConfig)
    """The algorithm."""

    def __post_init__(self):
        if self.train_split not in TRAIN_SPLITS:
            raise ValueError(f"train_split must be one of {TRAIN_SPLITS} (never the held-out 'test'), got "
                             f"{self.train_split!r}")
        if self.obs not in OBS_KINDS:
            raise ValueError(f"unknown obs {self.obs!r}; known: {OBS_KINDS}")
        from ..perception.sampling import SAMPLER_VARIANTS

        if self.sampler not in SAMPLER_VARIANTS:
            raise ValueError(f"unknown sampler {self.sampler!r}; known: {list(SAMPLER_VARIANTS)}")
        if self.num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {self.num_envs}")
        if self.segmenter and self.obs.removesuffix("-frozen") != "points":
            raise ValueError(f"segmenter {self.segmenter!r} is for learned-mask observations ('points'), "
                             f"not obs {self.obs!r}")
        if self.command and self.obs == "state":
            raise ValueError("command names the target for a camera policy; a state policy reads its target point")
        if self.estimator and self.obs not in ("points", "points-gt"):
            raise ValueError(f"estimator {self.estimator!r} estimates the task state from part point clouds: it needs "
                             f"obs 'points' or 'points-gt', not {self.obs!r}")
        if self.target_noise < 0 or (self.target_noise > 0 and self.obs != "state"):
            raise ValueError(f"target_noise perturbs the state observation's target point: it needs obs 'state' and a "
                             f"std >= 0 m, got obs {self.obs!r}, target_noise {self.target_noise}")
        if self.init_critics and not self.init_policy:
            raise ValueError("init_critics starts from a run's critics: it needs init_policy (the run's checkpoint.pt)")
        if self.steps <= 0 or self.batch_size <= 0 or self.updates_per_step < 0:
            raise ValueError(f"need steps > 0, batch_size > 0, updates_per_step >= 0, got {self}")
        if not 0 <= self.demo_fraction < 1 or self.bc_steps < 0 or self.critic_warmup < 0:
            raise ValueError(f"need 0 <= demo_fraction < 1, bc_steps >= 0 and critic_warmup >= 0, got "
                             f"{self.demo_fraction}, {self.bc_steps}, {self.critic_warmup}")
        if self.keep_best and (self.eval_split != self.val_split or self.eval_every <= 0):
            raise ValueError(f"keep_best selects a model on the periodic evaluations: it needs them on the run's "
                             f"validation objects, eval_split {self.val_split!r} for train_split {self.train_split!r} "
                             f"(never the test ids), and eval_every > 0, got {self.eval_split!r}, {self.eval_every}")
        if self.confirm_episodes < 0 or (self.confirm_episodes and not self.keep_best):
            raise ValueError(f"confirm_episodes re-measures keep_best's candidates: it needs keep_best and a count "
                             f">= 0, got keep_best {self.keep_best}, confirm_episodes {self.confirm_episodes}")
        if (self.bc_steps or self.critic_warmup) and not self.demos:
            raise ValueError("bc_steps and critic_warmup need a demonstration file (demos)")
        if self.snapshot_every < 0 or (self.snapshot_every and self.snapshot_every % self.checkpoint_every):
            raise ValueError(f"snapshot_every keeps some of the checkpoints: it needs 0 or a multiple of checkpoint_every "
                             f"({self.checkpoint_every}), got {self.snapshot_every}")
        # Derived fields (frozen dataclass: set once, here).
        derive = {"start_steps": 0 if self.demos else 2_000, "update_after": 0 if self.demos else 1_000,
                  "deterministic_every": 4 if self.agent.cost_estimate == "deterministic" else 0}
        for name, value in derive.items():
            if getattr(self, name) is None:
                object.__setattr__(self, name, value)
        if self.agent.compile is None:
            object.__setattr__(self, "agent", replace(self.agent, compile=self.steps >= COMPILE_MIN_STEPS))
        if self.agent.cost_estimate == "deterministic" and self.deterministic_every < 1:
            raise ValueError("cost_estimate 'deterministic' needs deterministic episodes (deterministic_every >= 1)")
        if self.start_steps < 0 or self.update_after < 0:
            raise ValueError(f"need start_steps >= 0 and update_after >= 0, got {self.start_steps}, {self.update_after}")
        # with an estimator the agent reads a state observation, not the points
        object.__setattr__(self, "agent", self.agent.for_points(self.obs in POINT_OBS and not self.estimator))

    @property
    def val_split(self) -> str:
        """The split of this run's validation episodes: fresh objects of its training
        distribution (the sampled split it trains on; 'sample' for 'train')."""
        return "sample" if self.train_split == "train" else self.train_split


POINT_FAST_OPTIONS = dict(encoder_precision="bf16", target_encoder=False, encoder_grad_rows=64)
"""The point run's three fast AgentConfig options together, the set that the throughput
benchmark and the learning pilot measure (BENCHMARKS.md, results/pilots/point-fast: about
3x the env steps per second of the default, but it learned and lost its policy again on
PointPendulum-v1; the bf16 encoder alone learned the default's curve)."""

SAVED_AGENT_DEFAULTS = {"precision": "fp32", "lambda_max": None, "point_centroids": False, "budget_unit": "step",
                        "cost_action": "sampled", "cost_smoothing": 0.0,
                        "encoder_precision": "fp32", "encoder_grad_rows": None, "target_encoder": True,
                        "encoder_freeze_step": None}
"""AgentConfig fields added after runs were saved, at the value those runs had (float32;
an unbounded multiplier; a PointNet without part centroids, trained on every row, with a
target copy, never frozen), for files that predate them."""
SAVED_RUN_DEFAULTS = {"obs_version": 1, "sampler": "fcua", "command": False, "segmenter": "", "estimator": "",
                      "init_critics": False, "target_noise": 0.0}
"""The same for TrainConfig (version 1's observation; the paper's sampler; no command; the
shipped segmenter; no estimator; an actor-only init; the true target)."""


def train_config_from_dict(d: dict, saved: bool = False) -> TrainConfig:
    """The TrainConfig of its ``asdict`` form (a grid trial; ``saved``: a run's saved config,
    whose missing newer fields take the values that run had): lists back to tuples."""
    d = dict(d)
    agent = dict(d.pop("agent", {}))
    if "objects" in d:
        d["objects"] = tuple(d["objects"])
    for k in ("hidden", "pid_gains"):
        if k in agent:
            agent[k] = tuple(agent[k])
    if agent.get("budget") is not None:
        agent["budget"] = tuple(tuple(p) for p in agent["budget"])
    if saved:  # fields a run's file predates take the value that run had
        agent = {**SAVED_AGENT_DEFAULTS, **agent}
        d = {**SAVED_RUN_DEFAULTS, **d}
    return TrainConfig(agent=AgentConfig(**agent), **d)
