"""Episodes of a policy on chosen scenarios: trajectories, their file, and the Figs. 21-23 style plots.

:func:`run_episodes` runs one full episode per requested scenario in a single jitted ``lax.scan`` over
T_max steps, vmapped over the scenarios. An environment that terminates is frozen there (its later
steps are masked out by ``alive``), so every trajectory is exactly what one episode of the MDP gave.

``mudpit rollout --policy {random,heuristic} --scenario ID --out DIR`` writes

* ``trajectory.npz`` - plain arrays (no pickles), one row per step: time, action, filtered commands,
  drum position, yaw, both bodies' poses (joint and rear-wheel positions, the axes of both frames),
  articulation, oscillation, wheel slips and spins, drum sinkage, reward and every info entry, with a
  format version (:func:`read_trajectory` refuses other versions; ``mudpit view`` replays the file);
* ``path3d.png`` - the drum's path over the pit surface (paper Fig. 21 style);
* ``climb_height.png`` - climb height d - h_sink against time, with the pit depth (Fig. 22 style);
* ``adhesion_path.png`` - the adhesion met along the path, coloured by adhesion zone (Fig. 23 style).
"""

from __future__ import annotations

import functools
import io
import json
import zipfile
import zlib
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from mudpit.agents.heuristic import RecoveryHeuristic
from mudpit.agents.policy import RandomPolicy
from mudpit.env.functional import ZONES, MudPitEnv, machine_points, reset_to, select_state, step_to
from mudpit.experiments.store.files import atomic_write_bytes, load_error_text, save_figure
from mudpit.options import ROLLOUT_POLICIES
from mudpit.terrain.pit import height_at_points

#: The class of each of :data:`mudpit.options.ROLLOUT_POLICIES` (the command line's names).
POLICIES = dict(zip(ROLLOUT_POLICIES, (RandomPolicy, RecoveryHeuristic), strict=True))

# Version 1 files (before the poses were recorded) carry no version entry; bump on any change of keys,
# shapes or meaning so that old files are refused instead of misread.
TRAJECTORY_FORMAT_VERSION = 2
# What a replay needs besides the metadata; every entry is per step except ``start_pos``.
TRAJECTORY_KEYS = (
    "time_s",
    "start_pos",
    "drum_pos",
    "joint_pos",
    "rear_wheel_pos",
    "front_axes",
    "rear_axes",
    "articulation",
    "oscillation",
    "wheel_slip",
    "wheel_spin",
    "drum_sinkage",
    "mu_eff",
    "climb_height",
    "success",
    "failure",
)


def make_policy(name: str):
    if name not in POLICIES:
        raise ValueError(f"unknown policy {name!r}; valid policies: {', '.join(POLICIES)}")
    return POLICIES[name]()


@functools.partial(jax.jit, static_argnames=("policy",))
def run_episodes(params, policy, policy_params, key, scenarios, heading_index=0):
    """One episode per entry of ``scenarios`` (indices into the bank): a dict of (n, T_max, ...) arrays.

    ``policy`` is static (its definition); ``policy_params`` (network weights, ``()`` for a reference
    controller) and the environment ``params`` are traced arguments, so one compiled rollout serves
    every checkpoint and every scenario bank of the same shape.

    ``alive[t]`` is True for the steps the episode really took (up to and including the terminal one).
    """

    def episode(scenario, k):
        k_init, k_run = jax.random.split(k)
        obs, state = reset_to(params, scenario, heading_index)

        def body(carry, k_t):
            obs, state, pstate, done = carry
            action, pstate_next = policy.act(policy_params, pstate, obs, k_t, state, params)
            obs_next, state_next, reward, info = step_to(params, state, action)
            sensors = state_next.sensors
            pose = machine_points(params.vehicle, state_next.vehicle)
            record = {
                "alive": ~done,
                "action": action,
                "command": state_next.command,
                "drum_pos": state_next.sensors.drum_pos,
                "yaw": sensors.yaw,
                "joint_pos": pose.joint,
                "rear_wheel_pos": pose.rear_wheels,
                "front_axes": pose.front_axes,
                "rear_axes": pose.rear_axes,
                "articulation": sensors.articulation,
                "oscillation": sensors.oscillation,
                "wheel_slip": sensors.wheel_slip,
                "wheel_spin": sensors.spin,
                "drum_sinkage": sensors.drum_sinkage,
                "obs": obs_next,
                "reward": reward,
                **{k: v for k, v in info.items() if k != "final_obs"},
            }
            # A finished episode is frozen: the state stops, later records are masked by ``alive``.
            keep = lambda new, old: jnp.where(done, old, new)  # noqa: E731
            carry = (
                keep(obs_next, obs),
                select_state(done, state, state_next),
                jax.tree.map(keep, pstate_next, pstate),
                done | info["terminated"] | info["truncated"],
            )
            return carry, record

        carry0 = (obs, state, policy.init(k_init), jnp.bool_(False))
        keys = jax.random.split(k_run, params.config.t_max)
        _, trajectory = jax.lax.scan(body, carry0, keys)
        trajectory["start_pos"] = state.sensors.drum_pos
        return trajectory

    scenarios = jnp.asarray(scenarios, jnp.int32)
    return jax.vmap(episode)(scenarios, jax.random.split(key, scenarios.shape[0]))


def episode_summary(traj: dict, index: int = 0) -> dict:
    """Outcome of episode ``index`` of a :func:`run_episodes` result (plain Python values)."""
    alive = np.asarray(traj["alive"][index])
    steps = int(alive.sum())
    last = steps - 1
    return {
        "steps": steps,
        "success": bool(traj["success"][index][last]),
        "failure": bool(traj["failure"][index][last]),
        "truncated": bool(traj["truncated"][index][last]),
        "timeout": bool(traj["timeout"][index][last]),
        "return": float(np.sum(np.asarray(traj["reward"][index]) * alive)),
        "max_climb_height_m": float(np.max(np.where(alive, traj["climb_height"][index], -np.inf))),
    }


def trajectory_arrays(traj: dict, index: int, dt: float) -> dict[str, np.ndarray]:
    """Episode ``index`` cut to the steps it took, as NumPy arrays with a time axis (s)."""
    alive = np.asarray(traj["alive"][index])
    out = {k: np.asarray(v[index])[alive] for k, v in traj.items() if k not in ("alive", "start_pos")}
    out["time_s"] = dt * np.arange(1, int(alive.sum()) + 1)
    out["start_pos"] = np.asarray(traj["start_pos"][index])
    return out


def write_trajectory(path, arrays: dict[str, np.ndarray], meta: dict) -> Path:
    """NPZ of plain arrays (``allow_pickle=False`` readable), the metadata as a JSON string array and the
    format version."""
    buf = io.BytesIO()
    np.savez_compressed(
        buf,
        format_version=np.int32(TRAJECTORY_FORMAT_VERSION),
        meta_json=np.array(json.dumps(meta)),
        **arrays,
    )
    return atomic_write_bytes(path, buf.getvalue())


def read_trajectory(path) -> tuple[dict[str, np.ndarray], dict]:
    """(arrays, metadata) of a file from :func:`write_trajectory`.

    A missing, truncated or corrupt file, a single array (an ``.npy``), one of another format version,
    one that lacks an entry the replay needs, holds text where numbers belong, no steps, times that do
    not increase or a non-finite pose raises ``ValueError`` naming the file and the problem.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"trajectory file {path} does not exist")
    try:
        loaded = np.load(path, allow_pickle=False)
        if isinstance(loaded, np.lib.npyio.NpzFile):
            with loaded as z:
                arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as err:
        raise ValueError(
            f"{path} is not a readable trajectory NPZ (truncated or corrupt?): {load_error_text(err)}"
        ) from None
    if not isinstance(loaded, np.lib.npyio.NpzFile):
        raise ValueError(
            f"{path} holds a single array (an .npy file renamed?), not a trajectory NPZ of named entries; "
            "record one with `mudpit rollout`"
        )
    version = arrays.pop("format_version", None)
    if version is None and not any(k in arrays for k in TRAJECTORY_KEYS):
        raise ValueError(
            f"{path} is not a trajectory (its entries {sorted(arrays)[:6]} are another file's: an episode "
            "log?); record a trajectory with `mudpit rollout`"
        )
    if version is None:
        raise ValueError(
            f"{path} has no format version (written before version {TRAJECTORY_FORMAT_VERSION}, without "
            "the poses a replay needs); record it again with `mudpit rollout`"
        )
    if version.shape != () or version.dtype.kind not in "iu" or int(version) != TRAJECTORY_FORMAT_VERSION:
        raise ValueError(
            f"{path} is trajectory format version {version}, this mudpit reads version "
            f"{TRAJECTORY_FORMAT_VERSION}; record it again with `mudpit rollout`"
        )
    missing = [k for k in (*TRAJECTORY_KEYS, "meta_json") if k not in arrays]
    if missing:
        raise ValueError(f"{path} lacks the entries {missing}")
    not_numbers = [k for k in TRAJECTORY_KEYS if arrays[k].dtype.kind not in "biuf"]
    if not_numbers:
        raise ValueError(f"{path}: the entries {not_numbers} hold text or other non-numbers; record it again")
    try:
        meta = json.loads(str(arrays.pop("meta_json")))
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: its metadata is not valid JSON ({err})") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{path}: its metadata is not a JSON object")
    time_s = arrays["time_s"]
    if time_s.ndim != 1:
        raise ValueError(f"{path}: time_s has shape {time_s.shape}, not one time per step")
    if time_s.size == 0:
        raise ValueError(f"{path} holds no steps: nothing to replay; record the episode again")
    if not (np.all(np.isfinite(time_s)) and np.all(np.diff(time_s) > 0)):
        raise ValueError(f"{path}: time_s does not increase step by step; record it again")
    steps = time_s.shape[0]
    for k in TRAJECTORY_KEYS:
        if k != "start_pos" and arrays[k].shape[:1] != (steps,):
            raise ValueError(f"{path}: {k} has {arrays[k].shape[:1]} rows, time_s has {steps}")
    for k in ("start_pos", "drum_pos", "joint_pos", "rear_wheel_pos", "front_axes", "rear_axes"):
        if not np.all(np.isfinite(arrays[k])):
            raise ValueError(f"{path}: {k} holds non-finite values")
    return arrays, meta


def episode_files(params, traj: dict, out_paths, meta: dict) -> list[Path]:
    """Write episode ``i`` of a :func:`run_episodes` result to ``out_paths[i]`` with its outcome in the
    metadata (``meta`` adds to it, e.g. the policy's name)."""
    written = []
    for i, path in enumerate(out_paths):
        summary = episode_summary(traj, i)
        scenario = params.bank.scenarios[int(traj["scenario"][i][0])]
        episode_meta = {
            "scenario": scenario.id,
            # the pit it was driven on, so that a replay can check it draws the same one
            "depth_m": scenario.depth,
            "a_m": scenario.a_m,
            "b_m": scenario.b_m,
            "mu_base": scenario.mu_base,
            "noise_seed": scenario.noise_seed,
            "outcome": outcome_of(summary),
            "dt_s": params.config.dt,
            **meta,
            **summary,
        }
        written.append(write_trajectory(path, trajectory_arrays(traj, i, params.config.dt), episode_meta))
    return written


def record_trajectories(
    env_params, policy, policy_params, scenario_ids, out_dir, key=None, label: str | None = None
) -> list[Path]:
    """One episode per scenario id (each must be in ``env_params.bank``), written as
    ``out_dir/<scenario id>.npz`` for ``mudpit view``; returns the paths.

    ``label`` names the policy in the replay's legend (default: the policy's class name)."""
    scenario_ids = list(scenario_ids)
    if not scenario_ids or len(set(scenario_ids)) != len(scenario_ids):
        raise ValueError(f"scenario_ids must name one or more distinct scenarios, got {scenario_ids}")
    indices = [env_params.bank.index_of(sid) for sid in scenario_ids]
    key = jax.random.PRNGKey(0) if key is None else key
    traj = jax.tree.map(np.asarray, run_episodes(env_params, policy, policy_params, key, indices))
    out = Path(out_dir)
    meta = {"policy": label or type(policy).__name__}
    return episode_files(env_params, traj, [out / f"{sid}.npz" for sid in scenario_ids], meta)


# ---- figures --------------------------------------------------------------------------------------------


def _figure(figsize):
    from matplotlib.figure import Figure

    return Figure(figsize=figsize)


def plot_path_3d(scenario, arrays, path):
    """Drum path over the pit surface (Fig. 21 style)."""
    import matplotlib.colors as mcolors

    fig = _figure((6.4, 5.0))
    # computed_zorder off: the path is drawn over the surface it lies on, not hidden under it
    ax = fig.add_subplot(projection="3d", computed_zorder=False)
    reach = max(scenario.a_m, scenario.b_m) * 1.3
    u = np.linspace(-reach, reach, 81)
    x, y = np.meshgrid(u, u)
    z = height_at_points(scenario.pit, np.stack([x, y], -1))
    norm = mcolors.Normalize(-scenario.depth, 0.0)
    ax.plot_surface(x, y, z, cmap="copper", alpha=0.45, linewidth=0, norm=norm, zorder=1)
    xyz = np.vstack([arrays["start_pos"][None], arrays["drum_pos"]])
    ground = height_at_points(scenario.pit, xyz[:, :2])
    ax.plot(xyz[:, 0], xyz[:, 1], ground, color="tab:blue", lw=2.0, label="drum path", zorder=3)
    ax.scatter(*xyz[0, :2], ground[0], color="k", s=20, label="start", zorder=4)
    ax.scatter(*xyz[-1, :2], ground[-1], color="tab:red", s=20, label="end", zorder=4)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(f"{scenario.id}: drum path over the pit", fontsize=9)
    ax.legend(loc="upper left", fontsize=8)
    return save_figure(fig, path)


def plot_climb_height(scenario, arrays, outcome: str, path):
    """Climb height d - h_sink against time, with the rim level d (Fig. 22 style)."""
    fig = _figure((6.4, 3.6))
    ax = fig.add_subplot()
    ax.plot(arrays["time_s"], arrays["climb_height"], color="tab:blue", label="climb height d - h_sink")
    ax.axhline(scenario.depth, color="k", ls="--", lw=1, label=f"rim, d = {scenario.depth:.2f} m")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("climb height (m)")
    ax.set_title(f"{scenario.id}: {outcome}", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return save_figure(fig, path)


def plot_adhesion_path(scenario, arrays, path):
    """Adhesion along the path: the field at the drum and mu_eff, points coloured by zone (Fig. 23)."""
    fig = _figure((6.4, 3.6))
    ax = fig.add_subplot()
    step = np.linalg.norm(
        np.diff(np.vstack([arrays["start_pos"][None], arrays["drum_pos"]])[:, :2], axis=0), axis=1
    )
    s = np.cumsum(step)
    ax.plot(s, arrays["mu_eff"], color="0.4", lw=1, label="mu_eff (contact patch)")
    colours = ("tab:red", "tab:orange", "tab:green")
    for k, name in enumerate(ZONES):
        sel = arrays["adhesion_zone"] == k
        ax.scatter(s[sel], arrays["mu_point"][sel], s=8, color=colours[k], label=f"{name} adhesion zone")
    ax.axhline(scenario.mu_base, color="k", ls=":", lw=1, label=f"mu_base = {scenario.mu_base:.2f}")
    ax.set_xlabel("distance driven by the drum (m)")
    ax.set_ylabel("adhesion coefficient")
    ax.set_title(f"{scenario.id}: adhesion along the path", fontsize=9)
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    return save_figure(fig, path)


def outcome_of(summary: dict) -> str:
    return "success" if summary["success"] else "failure" if summary["failure"] else "timeout"


def rollout(policy_name: str, scenario_id: str, out_dir, seed: int = 0) -> dict:
    """Run one episode and write the trajectory and the three figures; returns the summary."""
    policy = make_policy(policy_name)
    env = MudPitEnv(scenario_ids=[scenario_id])
    params = env.default_params
    traj = jax.tree.map(np.asarray, run_episodes(params, policy, (), jax.random.PRNGKey(seed), [0]))
    summary = episode_summary(traj, 0)
    scenario = params.bank.scenarios[0]
    arrays = trajectory_arrays(traj, 0, params.config.dt)
    outcome = outcome_of(summary)
    meta = {"policy": policy_name, "scenario": scenario_id, "seed": seed, "outcome": outcome, **summary}
    out = Path(out_dir)
    files = [
        *episode_files(params, traj, [out / "trajectory.npz"], {"policy": policy_name, "seed": seed}),
        plot_path_3d(scenario, arrays, out / "path3d.png"),
        plot_climb_height(scenario, arrays, outcome, out / "climb_height.png"),
        plot_adhesion_path(scenario, arrays, out / "adhesion_path.png"),
    ]
    return {**meta, "files": [str(f) for f in files]}
