"""BatchSim: B sphere-world games at once, batch-first, one numba kernel per step.

One step of length ``dt`` holds the obstacles' velocity commands (zero-order hold, as an RL action is) and
integrates the robot's feedback law in *substeps* bounded by the clearance:

* the robot never moves more than ``substep_fraction`` (default 0.5) of its current clearance in one
  substep, nor more than that fraction of its free path to any sphere *in that sphere's moving frame* (robot
  and obstacle both move on straight lines within a substep), so neither its own motion nor an obstacle's can
  carry it across a surface within a substep (no tunnelling, at any k); in the repulsive layer (about
  ``0.15/k`` thick) this takes many substeps, hence the large budget ``max_substeps`` (4096 per step);
  if the clearance is so small that the substep budget ``max_substeps`` would run out, the robot is slowed
  instead of stepping further; coming within ``1e-8 rho0`` of a surface counts as contact (a collision), and
  so does running out of substeps while driving into a surface less than ``1e-6 rho0`` ahead, so a law that
  drives into an obstacle is counted, not stalled;
* collisions are detected *continuously*: within a substep robot and obstacles move on straight lines, and the
  closest approach of the relative segment is checked against the obstacle radius;
* capture is detected the same way: the robot reaches the target sphere's surface (within ``capture_tol``)
  or its relative path crosses it;
* obstacles are kept valid whatever they are told: each obstacle in turn moves, slides along (is projected
  out of) any sphere it would come within ``separation`` of, and stays put if sliding does not help; the
  target yields the same way. The state is therefore valid (Assumption 2 with ``delta + sqrt(eps) =
  separation``) after every substep. An adversary may still corner the robot: that is a collision, counted.

Events per world: ``CAPTURE``, ``COLLISION`` (``collided_with``: 0 the workspace boundary, ``j + 1``
obstacle j), ``TIMEOUT`` after ``horizon`` steps. Finished worlds are frozen until :meth:`BatchSim.reset`.
No Python loop runs over worlds; the kernel runs worlds in parallel threads for large B, each world
independently, so results do not depend on the batch composition or the thread count.
"""

from __future__ import annotations

import inspect
import warnings
from dataclasses import dataclass
from typing import Any, Protocol

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from navgame import jit
from navgame.core.navfn import evaluate_batch
from navgame.core.world import InvalidWorldError, SphereWorld
from navgame.sim import kernel
from navgame.sim.params import KINEMATIC_NAMES, RUNNING, RobotLaw, SimParams, TargetLaw

__all__ = ["BatchSim", "SimState", "KernelController", "KernelTargetMotion", "reset_hook"]

FloatArray = NDArray[np.float64]
_PARALLEL_MIN = 256


class KernelController(Protocol):
    """What the simulator needs of a robot controller (:mod:`navgame.policies.controllers` implements it).

    ``law`` selects the kernel's feedback law; ``params_array()`` its parameters (3 floats); ``EXTERNAL`` and
    ``FILTERED`` controllers give a velocity per step through ``velocity(sim)`` (B, n), held over the step.
    """

    law: RobotLaw
    name: str

    def params_array(self) -> FloatArray: ...

    def reset(self, sim: BatchSim, mask: NDArray[np.bool_] | None = None) -> None: ...

    def velocity(self, sim: BatchSim) -> FloatArray: ...


_TAKES_MASK: dict[type, bool] = {}
_WARNED: set[type] = set()


def reset_hook(
    obj: Any, sim: BatchSim, mask: NDArray[np.bool_] | None = None, warn_partial: bool = True
) -> None:
    """``obj.reset(sim, mask)``: a policy's (an adversary's or a controller's) hook after the worlds ``mask``
    ((B,) bool; None: every world, a new batch) started a new episode, which must keep the other worlds'
    per-world state.

    A hook written as ``reset(self, sim)`` (no mask) is called with the whole batch, which resets every
    world's state when one restarts; a partial reset warns once per class, naming the fix. With
    ``warn_partial`` False such a hook is not called for a partial reset at all (a controller's, which
    :meth:`BatchSim.reset_worlds` did not call before masks existed)."""
    hook = getattr(obj, "reset", None)
    if hook is None:
        return
    cls = type(obj)
    if cls not in _TAKES_MASK:
        try:
            params = inspect.signature(hook).parameters.values()
        except (TypeError, ValueError):
            params = ()  # type: ignore[assignment]
        _TAKES_MASK[cls] = any(p.kind == p.VAR_KEYWORD for p in params) or "mask" in [p.name for p in params]
    if _TAKES_MASK[cls]:
        hook(sim, mask=mask)
        return
    if not warn_partial and mask is not None:
        return  # a partial reset the hook was never called for before masks existed
    if mask is not None and not bool(np.all(mask)):
        name = getattr(obj, "name", cls.__name__)
        if cls not in _WARNED:
            _WARNED.add(cls)
            warnings.warn(
                f"{name!r} ({cls.__qualname__}) has reset(sim) without a mask, so restarting some worlds "
                "resets every world's state; define reset(self, sim, mask=None) and reset only the rows mask "
                "selects",
                stacklevel=2,
            )
    hook(sim)


class KernelTargetMotion(Protocol):
    """What the simulator needs of a target motion (:mod:`navgame.policies.motions` implements it)."""

    def setup(
        self, params: SimParams, start: FloatArray, seeds: NDArray[np.int64]
    ) -> tuple[TargetLaw, FloatArray, FloatArray]:
        """The kernel's law, per-world parameters (B, 2n + 2) and waypoints (B, W, n) for these starts."""
        ...


def static_target_setup(start: FloatArray) -> tuple[TargetLaw, FloatArray, FloatArray]:
    """The :class:`KernelTargetMotion` setup of a target that stays put."""
    B, n = start.shape
    return TargetLaw.STATIC, np.zeros((B, 2 * n + 2)), np.zeros((B, 1, n))


@dataclass
class SimState:
    """The batch's state arrays (all batch-first); views, owned by the simulator."""

    robot: FloatArray
    heading: FloatArray
    obstacles: FloatArray
    target: FloatArray
    t: FloatArray
    steps: NDArray[np.int64]
    outcome: NDArray[np.int8]
    collided_with: NDArray[np.int64]
    min_clearance: FloatArray
    robot_velocity: FloatArray
    obstacle_velocity: FloatArray
    phi: FloatArray
    seeds: NDArray[np.int64]
    capture_time: FloatArray
    """Time of the first capture (NaN before); in tracking mode (``capture_ends=False``) the episode runs on."""


class BatchSim:
    """B games of one scenario, stepped together.

    Parameters
    ----------
    params:
        Geometry, speed caps and integration settings (:class:`SimParams`).
    controller:
        The robot's controller (:class:`KernelController`, e.g. from :mod:`navgame.policies.controllers`).
    target_motion:
        How the target moves (:class:`KernelTargetMotion`, e.g. from :mod:`navgame.policies.motions`);
        ``None``: static.
    """

    def __init__(
        self,
        params: SimParams,
        controller: KernelController,
        target_motion: KernelTargetMotion | None = None,
    ) -> None:
        self.params = params
        self.controller = controller
        self.target_motion = target_motion
        self._orad = np.asarray(params.obstacle_radii, dtype=np.float64)
        self._state: SimState | None = None
        jit.compile_notice()  # the first simulator of a process with a cold numba cache says so, once

    @property
    def state(self) -> SimState:
        """The batch's state arrays (views owned by the simulator); an error before :meth:`reset`."""
        if self._state is None:
            raise RuntimeError("call BatchSim.reset(...) before using the simulator")
        return self._state

    @property
    def obstacle_radii(self) -> FloatArray:
        """Obstacle radii (m,) in world units."""
        return self._orad

    # ---------------------------------------------------------------- set-up
    @property
    def batch_size(self) -> int:
        """Number of worlds B (0 before :meth:`reset`)."""
        return 0 if self._state is None else int(self._state.robot.shape[0])

    def reset(
        self,
        seeds: ArrayLike,
        robot: ArrayLike,
        obstacles: ArrayLike,
        target: ArrayLike,
        heading: ArrayLike | None = None,
    ) -> SimState:
        """Start B games from the given positions (validated); ``seeds`` (B,) key each world's randomness."""
        p = self.params
        seeds = np.atleast_1d(np.asarray(seeds, dtype=np.int64))
        B = seeds.shape[0]
        robot = np.array(np.broadcast_to(np.asarray(robot, np.float64), (B, p.n)))
        obstacles = np.array(np.broadcast_to(np.asarray(obstacles, np.float64), (B, p.m, p.n)))
        target = np.array(np.broadcast_to(np.asarray(target, np.float64), (B, p.n)))
        world = SphereWorld(p.rho0, obstacles, self._orad, target, p.target_radius, separation=p.separation)
        if not np.all(world.contains(robot)):
            b = int(np.argmin(world.contains(robot)))
            raise InvalidWorldError(f"robot start {robot[b]} of world {b} is not in the free space")
        if heading is None:
            d = target - robot
            heading = np.arctan2(d[:, 1], d[:, 0])
        heading = np.array(np.broadcast_to(np.asarray(heading, np.float64), (B,)))
        self._state = SimState(
            robot=robot,
            heading=heading,
            obstacles=obstacles,
            target=target,
            t=np.zeros(B),
            steps=np.zeros(B, np.int64),
            outcome=np.zeros(B, np.int8),
            collided_with=np.full(B, -1, np.int64),
            min_clearance=np.full(B, np.inf),
            robot_velocity=np.zeros((B, p.n)),
            obstacle_velocity=np.zeros((B, p.m, p.n)),
            phi=np.zeros(B),
            seeds=seeds,
            capture_time=np.full(B, np.nan),
        )
        self._tmode, self._tparams, self._waypoints = self._target_setup(target, seeds)
        self._wp_idx = np.zeros(B, np.int64)
        self._ext = np.zeros((B, p.n))
        self._v_robot = np.full(B, p.v_robot_max)
        self._v_obst = np.full(B, p.v_obstacle_max)
        reset_hook(self.controller, self)
        self._prepare_kernel_args()
        self._update_phi()
        return self._state

    def _target_setup(
        self, target: FloatArray, seeds: NDArray[np.int64]
    ) -> tuple[TargetLaw, FloatArray, FloatArray]:
        if self.target_motion is None:
            return static_target_setup(target)
        return self.target_motion.setup(self.params, target, seeds)

    @property
    def v_robot_max(self) -> FloatArray:
        """Per-world robot speed caps (B,), ``params.v_robot_max`` unless :meth:`set_speed_caps` changed them."""
        return self._v_robot

    @property
    def v_obstacle_max(self) -> FloatArray:
        """Per-world obstacle speed caps (B,)."""
        return self._v_obst

    def set_speed_caps(
        self, idx: ArrayLike, v_robot_max: ArrayLike | None = None, v_obstacle_max: ArrayLike | None = None
    ) -> None:
        """Per-world speed caps for the worlds ``idx`` (a ratio curriculum, or all ratios of a sweep in one
        batch); they hold until the next :meth:`reset` (``reset_worlds`` keeps them)."""
        _ = self.state  # an error before reset()
        ii = np.asarray(idx, dtype=np.int64)
        for name, val, arr, lo in (
            ("v_robot_max", v_robot_max, self._v_robot, 0.0),
            ("v_obstacle_max", v_obstacle_max, self._v_obst, -1.0),
        ):
            if val is None:
                continue
            v = np.asarray(val, np.float64)
            if not np.all(np.isfinite(v)) or np.any(v <= lo):
                raise ValueError(f"{name} caps must be finite and {'> 0' if lo == 0 else '>= 0'}, got {v}")
            arr[ii] = v

    def reset_worlds(
        self,
        idx: ArrayLike,
        seeds: ArrayLike,
        robot: ArrayLike,
        obstacles: ArrayLike,
        target: ArrayLike,
        heading: ArrayLike | None = None,
    ) -> None:
        """Restart the worlds ``idx`` (in place, e.g. the auto-reset of a VecEnv); the others are untouched.
        The controller's hook resets those worlds' state (:func:`reset_hook`).

        ``seeds`` (K,), ``robot`` (K, n), ``obstacles`` (K, m, n), ``target`` (K, n) for the K worlds.
        """
        s = self.state
        p = self.params
        idx = np.atleast_1d(np.asarray(idx, dtype=np.int64))
        K = idx.shape[0]
        if K == 0:
            return
        seeds = np.atleast_1d(np.asarray(seeds, dtype=np.int64))
        robot = np.asarray(robot, np.float64).reshape(K, p.n)
        obstacles = np.asarray(obstacles, np.float64).reshape(K, p.m, p.n)
        target = np.asarray(target, np.float64).reshape(K, p.n)
        world = SphereWorld(p.rho0, obstacles, self._orad, target, p.target_radius, separation=p.separation)
        if not np.all(world.contains(robot)):
            raise InvalidWorldError("a robot start passed to reset_worlds is not in the free space")
        if heading is None:
            d = target - robot
            heading = np.arctan2(d[:, 1], d[:, 0])
        s.robot[idx] = robot
        s.obstacles[idx] = obstacles
        s.target[idx] = target
        s.heading[idx] = heading
        s.seeds[idx] = seeds
        s.t[idx] = 0.0
        s.steps[idx] = 0
        s.outcome[idx] = RUNNING
        s.collided_with[idx] = -1
        s.min_clearance[idx] = np.inf
        s.robot_velocity[idx] = 0.0
        s.capture_time[idx] = np.nan
        s.obstacle_velocity[idx] = 0.0
        _mode, tparams, waypoints = self._target_setup(target, seeds)
        self._tparams[idx] = tparams
        self._waypoints[idx] = waypoints
        self._wp_idx[idx] = 0
        s.phi[idx] = self._phi(robot, obstacles, target)
        restarted = np.zeros(s.robot.shape[0], bool)
        restarted[idx] = True
        reset_hook(self.controller, self, restarted, warn_partial=False)

    def _update_phi(self) -> None:
        s = self.state
        s.phi[:] = self._phi(s.robot, s.obstacles, s.target)

    def _phi(self, robot: FloatArray, obstacles: FloatArray, target: FloatArray) -> FloatArray:
        """phi (the reported ``k``) at the robots (K, n) in the valid worlds ``obstacles`` (K, m, n),
        ``target`` (K, n), in units of rho0."""
        p = self.params
        r0 = p.rho0
        return evaluate_batch(
            1.0, obstacles / r0, self._orad / r0, target / r0, p.target_radius / r0, robot / r0, p.report_k
        ).phi

    def world(self) -> SphereWorld:
        """The current sphere worlds (batch ``(B,)``), without re-validation."""
        s = self.state
        p = self.params
        return SphereWorld(p.rho0, s.obstacles, self._orad, s.target, p.target_radius, p.separation, False)

    # ------------------------------------------------------------------ step
    def step(
        self,
        obstacle_velocity: ArrayLike,
        robot_velocity: ArrayLike | None = None,
        *,
        obstacle_scale: float = 1.0,
        robot_scale: float = 1.0,
    ) -> SimState:
        """Advance every running world by ``dt``.

        ``obstacle_velocity`` (B, m, n): velocities in world units per time, times ``obstacle_scale`` (pass
        actions in [-1, 1] with ``obstacle_scale=v_obstacle_max``), each clipped to ``v_obstacle_max``.
        ``robot_velocity`` (B, n): only for external controllers (default: ``controller.velocity(sim)``),
        times ``robot_scale``, clipped to ``v_robot_max``. NaN/inf or a wrong shape raise ``ValueError``.
        """
        s = self.state
        B, m, n = s.obstacle_velocity.shape
        v = obstacle_velocity if isinstance(obstacle_velocity, np.ndarray) else np.asarray(obstacle_velocity)
        if v.shape != s.obstacle_velocity.shape:
            raise ValueError(f"obstacle velocities must have shape (B, m, n) = {(B, m, n)}, got {v.shape}")
        if v.dtype != np.float64:
            v = v.astype(np.float64)
        bad = kernel.clip_rows(
            v.reshape(B * m, n),
            float(obstacle_scale),
            self._v_obst,
            s.outcome,
            max(m, 1),
            s.obstacle_velocity.reshape(B * m, n),
        )
        if bad >= 0:
            raise ValueError(
                f"obstacle velocities contain NaN or inf (world {bad // m}, obstacle {bad % m}); the "
                "adversary must output finite numbers"
            )
        if self._takes_velocity:
            rv = self.controller.velocity(self) if robot_velocity is None else robot_velocity
            rv = np.asarray(rv, dtype=np.float64)
            if rv.shape != s.robot.shape:
                raise ValueError(f"robot velocities must have shape (B, n) = {s.robot.shape}, got {rv.shape}")
            if kernel.clip_rows(rv, float(robot_scale), self._v_robot, s.outcome, 1, self._ext) >= 0:
                raise ValueError(
                    "robot velocities contain NaN or inf; the controller must output finite numbers"
                )
        if (
            B >= _PARALLEL_MIN
        ):  # chunks of worlds, one work buffer each (8 chunks per thread balance the load)
            kernel.step_parallel(*self._kargs, 8 * numba.get_num_threads())
        else:
            kernel.step_serial(*self._kargs)
        return s

    def _prepare_kernel_args(self) -> None:
        s = self.state
        p = self.params
        self._takes_velocity = RobotLaw(self.controller.law).takes_velocity  # the controller's, fixed
        values = {
            "target_radius": p.target_radius,
            "rho0": p.rho0,
            "dt": p.dt,
            "v_target_max": p.v_target_max,
            "separation": p.separation,
            "capture_tol": p.capture_tol,
            "substep_fraction": p.substep_fraction,
            "lookahead": p.lookahead,
            "omega_max": p.omega_max,
            "report_k": p.report_k,
            "max_substeps": p.max_substeps,
            "kinematics": int(KINEMATIC_NAMES[p.kinematics]),
            "robot_law": int(self.controller.law),
            "horizon": p.horizon,
            "target_law": int(self._tmode),
            "capture_ends": int(p.capture_ends),
        }
        fp = np.array([values[k] for k in kernel.FP], np.float64)
        ip = np.array([values[k] for k in kernel.IP], np.int64)
        state = (
            s.robot,
            s.heading,
            s.obstacles,
            s.target,
            s.t,
            s.steps,
            s.outcome,
            s.collided_with,
            s.min_clearance,
            s.robot_velocity,
            s.phi,
            s.capture_time,
        )
        drive = (s.obstacle_velocity, self._ext, self._v_robot)
        motion = (self._tparams, self._waypoints, self._wp_idx)
        self._kargs = (state, drive, motion, self._orad, fp, ip, self.controller.params_array())

    @property
    def done(self) -> NDArray[np.bool_]:
        """Per-world: has the episode ended (capture, collision or timeout)?"""
        return self.state.outcome != RUNNING
