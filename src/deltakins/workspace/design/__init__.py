"""Design optimisation (``deltakins design``): the geometry R, r, l1, l2 that meets a
required regular workspace best.

    >>> from deltakins.workspace import WorkspaceLimits
    >>> from deltakins.workspace.design import Requirement, design
    >>> limits = WorkspaceLimits.from_ini("configs/sim.ini")
    >>> res = design(limits, Requirement(1130.0, 250.0), "arms")
    >>> res.feasible, res.geometry, res.best.value        # verified; R, r, l1, l2 (mm); l1 + l2

The problem
-----------
Required: an upright cylinder on the z axis, diameter d and height h (its place along z
free, or its top fixed at ``z_top``), inside the **usable** workspace of
:mod:`~deltakins.workspace.grid` (every actuated joint within [MIN_LIMIT, MAX_LIMIT], the passive joints
within SWING_LIMIT, ELBOW_MIN..ELBOW_MAX, 1/cond(J) >= MIN_CONDITIONING: the tests
``deltakins check`` makes), and optionally a GCI over the cylinder of at least
``min_gci``, a guaranteed speed over it of at least ``min_speed``, arms no longer
than ``max_arms`` (l1 + l2).  Among the geometries within the bounds that meet all of
it, the best by one criterion (:data:`CRITERIA`):

* ``arms``: the smallest l1 + l2 (mm), the robot's size and, near enough, its moving
  mass (the forearms are the long, heavy links);
* ``gci``: the largest GCI over the required cylinder, the mean of 1/cond(J) over its
  volume (J in mm/rad throughout: no characteristic length), at the cylinder's best
  place along z;
* ``speed``: the largest guaranteed tool speed over the required cylinder, mm/s: the
  least, over its points, of the speed available in *every* direction with every
  joint at its MAX_VELOCITY (the radius of the sphere inscribed in the velocity
  polytope, :mod:`~deltakins.workspace.grid`), at the cylinder's best place along z.

At the same joint rates the tool speed grows with the arms (it is l1 times the joint
rate times a transmission factor), and the torque and the inertia that would stop it
are not modelled: ``speed`` therefore drives the lengths to their upper bounds unless
the bounds or ``max_arms`` cap them.  ``gci`` favours a cylinder small beside the
workspace (the well-conditioned core), so it too grows the robot to its bounds unless
capped; ``arms`` (with ``min_gci`` / ``min_speed`` if wanted) is the design criterion
proper.

What is searched
----------------
R and r enter the kinematics only as R - r: the seed's chain equation,
k_i w_i = p + p_i - b_i = p - (R - r) u_i, the Jacobians and the passive angles all
depend on the tool point and R - r alone.  The search is therefore over (R - r, l1,
l2); r is the config's (clipped into its bounds: the platform's size is set by the
tool and the gripper, not by the workspace) unless that puts R outside its bounds,
and R = r + (R - r).  The tool length lE is the config's, kept.  Without bounds
given, R ranges from half to twice the config's (its lower bound stands for the room
the motors need: the smallest arms come with the smallest base the bounds allow), l1
and l2 from a quarter to twice the config's, r is the config's.

The assessment of a geometry (:func:`assess`)
---------------------------------------------
r(z), the radius of the largest usable centred disc at height z, is the least over
directions of where a ray from the axis leaves the usable set (the C kernel
``dk_ws_ray_exit``: marching, then bisection), as in :mod:`.cylinder`.  The limits'
three-fold and mirror symmetry (equal joint ranges on the three joints) reduces the
directions to the sector 0..60 deg.  r(z) is sampled at heights z_k = k h/n, so that
n + 1 consecutive samples span the cylinder's height exactly; a cylinder whose bottom
is z_k fits where the least r over those samples is >= d/2.  GCI and speed over it
come from discs of points at the same heights (:func:`.scan.evaluate`).  Two
fidelities (lengths relative to L = l1 + l2; in a search, the heights' spacing is
relative to the middle of the bounds' L, the same for every geometry): ``coarse`` (z
every ~L/90, directions every 5 deg, rays marched in L/90 steps and bisected to
0.5 mm; ~3 ms) and ``fine`` (~L/600, 2 deg, L/180, 0.01 mm; ~40 ms).  Every
constraint is expressed as a slack in percent (of the radius, of 0.01 GCI, of the
speed asked for, of max_arms); the assessment's ``constraint`` is the largest, over
the places of the cylinder, of the least slack: >= 0 is feasible, and it varies
continuously with the geometry, as a local optimiser needs.  Where the top or the
bottom of the usable workspace is a nearly flat face (ELBOW_MIN, a joint limit) it
varies steeply: the cylinder's places are the samples' heights, so a face crossing
a sample moves it by millimetres.

The search (:func:`design`)
---------------------------
1. Global: a scrambled Sobol sample (``samples``, 1024 by default) of the bounds' box
   in (R - r, l1, l2), plus the config's own geometry, assessed coarse.
2. Local: COBYLA (scipy.optimize, derivative-free) in the box scaled to [0, 1], on
   fine assessments, from the best ``starts`` (3) coarse samples (the feasible ones
   by the criterion, at least 0.15 apart; filled up with the nearest to feasible),
   each run at most ``max_local`` (80) assessments, then once more from the best in
   smaller steps.  Its inequality constraints: the slack at the cylinder's place,
   each further constraint's best slack over the places and max_arms' slack apart
   (the optimum is usually a vertex where several meet: their minimum, one kinked
   function, would hide it from COBYLA's linear models).  The fine phase asks for
   margins (0.5 mm on the radius, 0.002 on the GCI, 0.2 % on the speed) so that what
   it finds survives the verification; the lengths are then rounded to 0.1 mm (to
   the nearest, else up).
3. Verified independently: points on the required cylinder's side (720 directions
   every 1 mm of height), its top and bottom discs (a 2.5 mm grid, coarser beyond
   Ø1260 mm: at most 200k points a disc) and 50000 inside it, at the place found,
   checked with the kinematics' own functions (Delta.inverse_status, passive_angles, condition_number:
   :func:`.cylinder.usable_by_kinematics`), its GCI and speed computed on a regular
   grid; and the design's full workspace scanned (``resolution_mm``, 5 mm) with
   :func:`.cylinder.largest_cylinder` at the required height (refined), which must be
   at least d wide.  Should the verification fail (the rays can step over a pocket
   thinner than their step, e.g. a dimple of the ELBOW_MIN face near the axis), the
   geometry is scaled up by 0.1 %, 0.3 %, 1 % (a scaled robot's usable workspace is
   the scaled set: a cylinder that fits keeps fitting) and verified again.
4. The config's own geometry, if it is in the bounds and meets the requirement, is
   assessed and verified the same way; should it be better by the criterion, it is
   the result (the search never reports a design worse than the one it was given).

The modules
-----------
:mod:`.problem` (the requirement, the bounds, the criteria), :mod:`.assessment`
(:func:`assess`), :mod:`.verification` (:func:`verify`), :mod:`.search`
(:func:`design`), :mod:`.report` (the JSON, the ini, the summary), :mod:`.plot`
(:func:`plot_design`), :mod:`.command` (``deltakins design``).  scipy is imported only
by a search, matplotlib only by a plot.
"""
# every name callers import from deltakins.workspace.design, from the module it lives in
from .problem import (CRITERIA, DEFAULT_BOUNDS, GEOMETRY, Bounds, Requirement, parse_bounds,
                      requirement_problem, search_problem)
from .assessment import FIDELITY, MARGIN_GCI, MARGIN_MM, MARGIN_SPEED, Assessment, assess
from .verification import Verification, _volume_grid, verify
from .search import ROUND_MM, DesignResult, Record, design
from .report import BEGIN, END, design_report, design_summary, write_ini
from .plot import plot_design
from .command import design_command

__all__ = ["Requirement", "Bounds", "Assessment", "Verification", "DesignResult", "CRITERIA",
           "assess", "verify", "design", "design_report", "write_ini", "plot_design",
           "parse_bounds", "design_summary", "design_command", "DEFAULT_BOUNDS"]
