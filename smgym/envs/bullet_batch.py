"""``PyBulletBatch``: B copies of a scenario's arm in ONE PyBullet client, one ``stepSimulation`` per control period.

A vector environment of B robots on PyBullet then needs one process and one client instead of B of each. Each robot
is a ``BulletArm`` of the scenario with its own copy of the scenario's obstacles (``ObstacleBodies``), the moving ones
driven by that robot's own motion objects (``motions[b]``) at its own clock ``t[b]``. Everything the batch returns
(joint states, clocks, link frames, points and contacts) is in the robot's own frame, as a scalar
batch of one of the scenario, in a client of its own, would report it.

Layout: offsets, not collision filters. Robot b's world (its arm's base and its obstacles) is translated by
``offsets[b]`` (m), on a square grid of pitch ``spacing`` = 2 x (the farthest the arm, 0.5 m added for its link
shells, or a colliding obstacle gets from the base) + 1 m, rounded up to whole metres (5 m for the Panda, 14 m for
paper-6r's 6 m arm), robot 0 at the scenario's own place; the broad phase then never pairs bodies of different
robots. The other way, all robots at one place with every cross-robot pair filtered out, agrees better but costs
more and does not scale:

- agreement (below): both bit for bit until an arm touches its obstacle; in contact, a shifted robot differs from
  its own client by round-off (3.4e-15 rad, 1.1e-12 rad/s over 400 periods with 253 contact points: its contact
  geometry is computed metres from the origin), the filtered layout still by 0.0;
- cost: one Panda-Reach step of 16 moving arms took 1.9-2.4 ms with offsets, 2.9-4.1 ms with group masks
  (``setCollisionFilterGroupMask``, one bit per robot: at most 31 robots) and 5.0-6.4 ms with pair filters
  (``setCollisionFilterPair`` for every link pair of every two robots, 20,000 calls at B = 16): at one place every
  link's bounding box overlaps those of all the other robots, and the broad phase visits all those pairs before a
  filter drops them (alternating, two runs, on the 2-core machine with training jobs running; at B = 4: 0.61, 0.73
  and 0.78 ms).

Round-off in contact is the agreement asked for; offsets win on cost and have no robot limit. PyBullet's own batch
example (``pybullet_robots/panda/batchsim3.py``) offsets its Pandas the same way.

Agreement with B separate clients (tests/test_bullet_batch.py: Panda-Reach, iiwa-Track and Panda-MovingObstacle,
B = 3, 400 periods of random piecewise-constant velocity commands up to the speed limits, one robot reset midway,
one paused for 40 periods): joint positions, velocities and clocks agree bit for bit (largest differences 0.0) for
every robot not in contact, and to round-off for one in contact (above). Why they are not merely close: Bullet
solves motors, joint limits and contacts island by island. A fixed-base arm with its contacts against its (static)
obstacles is an island of its own, and each island is solved alone, with its own iterations and residual test:
``numSolverIterations`` (50) and ``solverResidualThreshold`` (1e-7) are world settings, but they apply per island
(``reportSolverAnalytics``: in one step three iiwa arms used 9, 16 and 40 iterations). Islands merged into one
solve share the residual test, and then the robots no longer agree: with ``minimumSolverIslandSize=1024`` (islands
merged until they hold that many constraints) they differ by up to 5e-4 rad/s on Panda-Reach and iiwa-Track
and 1.1e-2 rad/s on Panda-MovingObstacle in contact, the size of the motors' unconverged error. PyBullet's
default keeps them apart (measured: 14-row iiwa islands merged only from a minimum size of 16); the batch sets
``minimumSolverIslandSize=0`` to be sure (in a world of one arm, a scalar backend's, the setting changes nothing).
``deterministicOverlappingPairs`` puts each robot's contact pairs in the same order as in its own client (they
are created in the same relative order), so its contact rows are solved in the same order.

A robot not ``running`` is stepped with the others and then put back: the positions and velocities of every
movable joint of its arm (the chain's and the held or passive ones) are read before the step and reset after it;
its clock and its obstacles stay where they were, and its motors keep their last command. Its joints come out
exactly as they were; the only trace the step can leave is in the warm-starting impulses of a contact it was in.

Costs (benchmarks/bullet_batch_speed.py, Panda-Reach, read + apply per period, against N scalar backends in one
process, alternated in one run on the loaded 2-core machine; two runs): 0.8-0.86x at N = 1 (the batch's fixed ~15-20
us a period of Python: the (B, n) checks, the clock array, the 2-D read), 0.98-1.00x at N = 4, 1.09x at 16,
0.96-1.05x at 32 and 0.80-0.82x at 64; 7-11x the robot periods per second of an ``AsyncVectorEnv`` of N ``ArmEnv``s
(one process each, N <= 16). So Bullet's step costs what B separate steps cost up to about 16-32 robots, and what
the batch saves is the processes, their pipes and their Python loops. Beyond that one client gets slower per robot:
Bullet's island callback (``MultiBodyInplaceSolverIslandCallback::processIsland``) scans the whole list of multibody
constraints (each joint's motor and limit) for every island, O(B^2) per step. PyBullet's profile timings
(``STATE_LOGGING_PROFILE_TIMINGS``, iiwa-Track) show ``processIslands`` at 37 us per robot and step for B = 8 and
112 us for B = 128, the solve inside it unchanged; per robot and period the batch cost 56, 64, 86 and 168 us at B =
8, 32, 64 and 128. For larger N use several batches of at most 16-32 robots (one client each): 64 Panda-Reach robots
as 4 batches of 16 ran 1.07-1.08x the scalar backends, as one batch 0.80-0.82x. ``read`` is one ``getJointStates``
per robot (PyBullet has no call that reads several bodies). Building costs a ``loadURDF`` per robot: 0.1-0.3 s per
Panda (meshes); 16 Pandas took 2.0 s, 64 took 7.8 s.
"""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np

from .._checks import positive
from ..geometry.motion import Crossing, ObstacleMotion, Static
from .bullet_client import connect

__all__ = ["PyBulletBatch"]

_MARGIN = 1.0  # m: the clearance between two robots' worlds at the closest, beyond their reaches
_ARM_SHELL = 0.5  # m: how far an arm's collision geometry may reach beyond the chain's joint and tool frames


class _Shifted(ObstacleMotion):
    """A robot's obstacle motion ``motion`` translated by ``offset`` (3,) m into the batch's shared world; it reads
    ``motion`` live, so reseeding the robot's motion object moves the body too."""

    def __init__(self, motion: ObstacleMotion, offset: np.ndarray):
        self.motion, self.offset = motion, offset
        self.start = self.pose(0.0)

    def pose(self, t: float) -> np.ndarray:
        T = self.motion.pose(t)
        T[:3, 3] += self.offset
        return T

    def origin(self, t: float) -> np.ndarray:
        return self.motion.origin(t) + self.offset

    def origin_velocity(self, t: float) -> np.ndarray:
        return self.motion.origin_velocity(t)

    def rotation(self, t: float) -> np.ndarray:
        return self.motion.rotation(t)

    def angular_velocity(self, t: float) -> np.ndarray:
        return self.motion.angular_velocity(t)


def _motion_reach(motion: ObstacleMotion, base: np.ndarray, horizon: float) -> float:
    """The farthest (m) the origin of ``motion`` gets from ``base`` (3,): over the box a ``Crossing`` draws its paths
    in, else over t in [0, horizon] s (every motion here is bounded or periodic, except ``Linear``, which keeps
    going: it counts for ``horizon``)."""
    if isinstance(motion, Crossing):
        corners = np.array([[x, y, z] for x in (motion.low[0], motion.high[0]) for y in (motion.low[1], motion.high[1])
                            for z in (motion.low[2], motion.high[2])])
        return float(np.linalg.norm(corners - base, axis=1).max())
    times = np.linspace(0.0, horizon, 2001)
    return max(float(np.linalg.norm(motion.origin(float(t)) - base)) for t in times)


class PyBulletBatch:
    """B copies of ``scenario``'s arm in one PyBullet client (DIRECT), each with its own obstacles and clock.

    Each joint is a velocity motor within the URDF's force limit. Physics: time step ``dt`` (one physics step per
    control period), ``numSubSteps=0``, ``deterministicOverlappingPairs=1``, gravity -9.81 m/s^2 along z, and
    ``minimumSolverIslandSize=0`` (each robot's island solved on its own, as in its own client: see the module
    docstring).

    Args:
        scenario: a loaded ``smgym.scenario.Scenario``.
        dt: the control period (s), also the physics step.
        robots: the number of robots B (>= 1).
        motions: per robot, the motion objects of the scenario's moving obstacles, in the scenario's order (B lists);
            the bodies follow them live (reseed them in place). None: each robot gets deep copies of the scenario's.
        spacing: the grid pitch (m) between the robots' worlds; None: from the arm's reach and the obstacles' extents.
        gui: open the PyBullet GUI (it needs a display) instead of a DIRECT client.

    Attributes:
        client: the PyBullet client id (None after ``close``).
        arms: the B ``BulletArm`` objects. Their own frame methods (``link_frames``, ``world_points``,
            ``base_frame``) answer in the shared world, shifted by ``offsets[b]``; this class's answer in the robot's.
        obstacles: per robot its ``ObstacleBodies`` (bodies in the shared world), or None without obstacles.
        motions: per robot the list of its moving obstacles' motion objects.
        offsets: (B, 3) m, where each robot's world sits in the shared one.
        t: (B,) s, each robot's clock: the time of its next physics step (its moving obstacles' time).
        n: joints per arm; ``dt`` s; ``num_robots`` B.
    """

    name = "pybullet"

    def __init__(self, scenario, dt: float, robots: int, *, motions: list | None = None,
                 spacing: float | None = None, gui: bool = False):
        import pybullet as p

        from .bullet_arm import BulletArm
        from .obstacle_bodies import ObstacleBodies

        if isinstance(robots, bool) or not isinstance(robots, (int, np.integer)) or robots < 1:
            raise ValueError(f"robots must be a positive integer, got {robots!r}")
        self._p = p
        self.dt = positive("dt", dt)
        self.num_robots = B = int(robots)
        self.n = n = scenario.robot.n
        moving = [o for o in scenario.obstacles if o.moving]
        self.motions = self._own_motions(motions, moving, B)
        base = np.asarray(scenario.robot.base, dtype=float)[:3, 3]
        pitch = self._spacing(scenario, base) if spacing is None else positive("spacing", spacing)
        cols = math.ceil(math.sqrt(B))
        self.offsets = np.array([[pitch * (b % cols), pitch * (b // cols), 0.0] for b in range(B)])
        self.t = np.zeros(B)
        self.client = cid = connect(gui)
        kw = {"physicsClientId": cid}
        self.arms, self.obstacles = [], []
        try:
            if gui:
                p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, **kw)
            p.setTimeStep(self.dt, **kw)
            p.setPhysicsEngineParameter(numSubSteps=0, deterministicOverlappingPairs=1, minimumSolverIslandSize=0, **kw)
            p.setGravity(0.0, 0.0, -9.81, **kw)
            for b in range(B):
                arm = BulletArm(cid, scenario.urdf_path(), scenario.robot, fixed_joints=scenario.fixed_joints)
                pos, orn = p.getBasePositionAndOrientation(arm.body, **kw)  # the base's COM frame: shift it
                p.resetBasePositionAndOrientation(arm.body, (np.asarray(pos) + self.offsets[b]).tolist(), orn, **kw)
                self.arms.append(arm)
            for b in range(B):
                own = iter(self.motions[b])
                shifted = [dataclasses.replace(o, motion=_Shifted(next(own), self.offsets[b])) if o.moving else
                           dataclasses.replace(o, motion=self._shifted_static(o.motion, self.offsets[b]))
                           for o in scenario.obstacles]
                self.obstacles.append(ObstacleBodies(cid, shifted) if shifted else None)
        except BaseException:
            if p.isConnected(cid):
                p.disconnect(cid)
            self.client = None
            raise
        # argument lists built once for read / apply
        self._bodies = [arm.body for arm in self.arms]
        self._indices = [arm.joint_indices.tolist() for arm in self.arms]
        movable = (p.JOINT_REVOLUTE, p.JOINT_PRISMATIC)
        self._movable = [[j for j in range(p.getNumJoints(body, **kw)) if p.getJointInfo(body, j, **kw)[2] in movable]
                         for body in self._bodies]
        self._moving = bool(moving)
        self._all = np.ones(B, dtype=bool)
        self._dts = np.full(B, self.dt)  # (an array: t += it is a little cheaper than t += dt)
        self.reset(np.zeros((B, n)))

    # ------------------------------------------------------------------ set-up
    @staticmethod
    def _own_motions(motions, moving: list, B: int) -> list[list]:
        if motions is None:
            return [[copy.deepcopy(o.motion) for o in moving] for _ in range(B)]
        motions = [list(m) for m in motions]
        if len(motions) != B or any(len(m) != len(moving) for m in motions):
            raise ValueError(f"motions must hold {B} lists (one per robot) of {len(moving)} motions (the scenario's "
                             f"moving obstacles {[o.name for o in moving]}), got lengths "
                             f"{[len(m) for m in motions]}")
        return motions

    def _spacing(self, scenario, base: np.ndarray) -> float:
        """Twice the farthest (m) the arm or a colliding obstacle's body gets from the arm's base, plus _MARGIN, rounded
        up to whole metres."""
        chain = scenario.robot
        arm = float(np.linalg.norm(chain.fixed[:, :3, 3], axis=1).sum() + np.linalg.norm(chain.tool[:3, 3]))
        reach = arm + _ARM_SHELL
        horizon = max(2.0 * float(scenario.t_max), 10.0)
        moving = iter(zip(*self.motions)) if self.motions and self.motions[0] else iter(())
        for o in scenario.obstacles:
            own = next(moving) if o.moving else (o.motion,)
            if o.collide:
                reach = max(reach, o.shape.radius + max(_motion_reach(mo, base, horizon) for mo in own))
        return float(math.ceil(2.0 * reach + _MARGIN))  # whole metres

    @staticmethod
    def _shifted_static(motion: Static, offset: np.ndarray) -> Static:
        T = np.array(motion.start)
        T[:3, 3] += offset
        return Static(T)

    # ------------------------------------------------------------------ checks
    def _check(self, name: str, value) -> np.ndarray:
        """``value`` as a finite float array (B, n), else ValueError naming ``name`` and the shape."""
        shape = (self.num_robots, self.n)
        try:
            a = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a float array of shape {shape} (robots, joints), got {value!r}") from None
        if a.shape != shape:
            raise ValueError(f"{name} must have shape {shape} (robots, joints), got shape {a.shape}")
        if not math.isfinite(sum(a.ravel().tolist())) and not np.isfinite(a).all():  # the sum: far cheaper
            bad = [(int(r), int(k)) for r, k in zip(*np.nonzero(~np.isfinite(a)))]
            raise ValueError(f"{name} of shape {shape} must be finite; non-finite at (robot, joint) {bad}")
        return a

    def _mask(self, name: str, value) -> np.ndarray:
        """``value`` as a bool array (B,) (None: all robots), else ValueError naming ``name``."""
        if value is None:
            return self._all
        a = np.asarray(value)
        if a.shape != (self.num_robots,) or a.dtype != np.bool_:
            raise ValueError(f"{name} must be a bool array of shape ({self.num_robots},), got "
                             f"{a.dtype} of shape {a.shape}")
        return a

    def _live(self) -> int:
        if self.client is None:
            raise RuntimeError("this PyBulletBatch is closed; create a new one")
        return self.client

    def _failure(self, error: Exception) -> Exception:
        """RuntimeError if the client is gone (it died or was disconnected), else ``error``."""
        if self._p.isConnected(physicsClientId=self.client):
            return error
        return RuntimeError(f"PyBullet client {self.client} is not connected (it died or was disconnected); "
                            "create a new environment")

    # ------------------------------------------------------------------ per period
    def reset(self, q: np.ndarray, qdot: np.ndarray | None = None, mask: np.ndarray | None = None) -> None:
        """Set the joints of the robots in ``mask`` (B,) bool (default: all) to ``q`` (B, n) rad and ``qdot`` (B, n)
        rad/s (default 0) instantly (``resetJointStatesMultiDof``; held joints to their values at rest), their motors
        commanded to ``qdot``, their clocks t[b] = 0 and their moving obstacles placed at t = 0. The other robots'
        rows are not used (but must be finite)."""
        self._live()
        q = self._check("q", q)
        v = np.zeros_like(q) if qdot is None else self._check("qdot", qdot)
        m = self._mask("mask", mask)
        try:
            for b in np.flatnonzero(m):
                self.arms[b].reset(q[b], v[b])
                if self.obstacles[b] is not None:
                    self.obstacles[b].place(0.0)
        except self._p.error as e:
            raise self._failure(e) from e
        self.t[m] = 0.0

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """Every robot's joint positions q (B, n) rad and velocities qdot (B, n) rad/s: fresh arrays, from one
        ``getJointStates`` per robot."""
        cid = self._live()
        get = self._p.getJointStates
        try:
            states = [get(body, idx, physicsClientId=cid) for body, idx in zip(self._bodies, self._indices)]
        except self._p.error as e:
            raise self._failure(e) from e
        return (np.array([[s[0] for s in robot] for robot in states]),
                np.array([[s[1] for s in robot] for robot in states]))

    def apply(self, qdot: np.ndarray, running: np.ndarray | None = None) -> None:
        """One control period for every robot: the motors of the robots ``running`` (B,) bool (default: all) are
        commanded ``qdot`` (B, n) rad/s (VELOCITY_CONTROL within the chain's effort limits, ``BulletArm.command``),
        their moving obstacles placed at their own clocks t[b]; ONE ``stepSimulation``; then t[b] += dt for them.
        A robot not running comes out exactly where it was: its joints' positions and velocities are put back after
        the step, and its clock and obstacles stay. Every row of ``qdot`` must be finite."""
        p, cid = self._p, self._live()
        qdot = self._check("qdot", qdot)
        run = self._mask("running", running)
        everyone = run is self._all or bool(run.all())
        try:
            for b in (range(self.num_robots) if everyone else np.flatnonzero(run)):
                self.arms[b].command(qdot[b])
                obs = self.obstacles[b]
                if self._moving:
                    obs.place(float(self.t[b]))
            held = [] if everyone else [(b, p.getJointStates(self._bodies[b], self._movable[b], physicsClientId=cid))
                                        for b in np.flatnonzero(~run)]
            if everyone:  # before the step (numpy's ufuncs are slower right after a step)
                self.t += self._dts
            else:
                self.t[run] += self.dt
            p.stepSimulation(physicsClientId=cid)
            for b, states in held:
                p.resetJointStatesMultiDof(self._bodies[b], self._movable[b], [[s[0]] for s in states],
                                           targetVelocities=[[s[1]] for s in states], physicsClientId=cid)
        except p.error as e:
            raise self._failure(e) from e

    # ------------------------------------------------------------------ robot frames
    def link_frames(self, b: int) -> np.ndarray:
        """Robot b's moving links' URDF frames (n, 4, 4) in its own frame (``BulletArm.link_frames``, offset undone)."""
        self._live()
        F = self.arms[b].link_frames()
        F[:, :3, 3] -= self.offsets[b]
        return F

    def world_points(self, b: int, chain=None) -> np.ndarray:
        """Robot b's ``chain.points`` (P, 3) m in its own frame, from PyBullet (``BulletArm.world_points``)."""
        self._live()
        return self.arms[b].world_points(chain) - self.offsets[b]

    def contacts(self, b: int) -> list[tuple[str, int, float]]:
        """PyBullet's contact points between robot b's arm and its own colliding obstacles after the last step:
        (obstacle name, arm link, contact distance m, < 0: penetration), as ``ObstacleBodies.contacts``."""
        self._live()
        obs = self.obstacles[b]
        try:
            return [] if obs is None else obs.contacts(self._bodies[b])
        except self._p.error as e:
            raise self._failure(e) from e

    def close(self) -> None:
        if self.client is not None and self._p.isConnected(self.client):
            self._p.disconnect(self.client)
        self.client = None
