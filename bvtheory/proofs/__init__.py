"""The basin prover: proved reach / leave / unresolved cells of the two-sensor vehicle's Euler map.

``bv.prove_basin`` (:func:`prove_basin`) chooses the form: :func:`prove_radial_basin` on the
exact (r, alpha) map of a radial stimulus, :func:`prove_pose_basin` on the full pose
(x, y, theta) otherwise. Both return a :class:`BasinProof`, whose ``save`` writes the certificate
that :mod:`bvtheory.certificates` re-verifies without any of this package's code.

The modules, bottom to top: ``_numpy_intervals`` (the NumPy interval engine and its compiler of
sympy expressions), ``_reduced_map`` (the exact maps, derived from :mod:`bvtheory.model`),
``_interval_map`` (a map's interval programs, interval linear algebra), ``_images`` (k-step
enclosures by Lohner's method), ``_labels`` (the all-successors rule), ``_radial_grid`` and
``_pose_grid`` (the cell complexes), ``_start_measure``, ``_radial_target`` and ``_pose_target``
(the proved targets), ``_result`` (:class:`BasinProof`), ``_radial`` and ``_pose`` (the two
provers), ``_prove_basin`` (the entry point). docs/proofs.md has the argument.
"""

from ._images import DEFAULT_MAX_GROWTH as DEFAULT_MAX_GROWTH
from ._images import DEFAULT_T_MAX as DEFAULT_T_MAX
from ._labels import LABELS as LABELS
from ._labels import LEAVE as LEAVE
from ._labels import REACH as REACH
from ._labels import UNRESOLVED as UNRESOLVED
from ._pose import DEFAULT_POSE_REFINE as DEFAULT_POSE_REFINE
from ._pose import DEFAULT_POSE_RESOLUTION as DEFAULT_POSE_RESOLUTION
from ._pose import prove_pose_basin as prove_pose_basin
from ._prove_basin import prove_basin as prove_basin
from ._radial import DEFAULT_REFINE as DEFAULT_REFINE
from ._radial import prove_radial_basin as prove_radial_basin
from ._radial_target import Target as Target
from ._reduced_map import from_reduced as from_reduced
from ._reduced_map import map_params as map_params
from ._reduced_map import pose_map as pose_map
from ._reduced_map import reduced_map as reduced_map
from ._reduced_map import to_reduced as to_reduced
from ._result import DEFAULT_RESOLUTION as DEFAULT_RESOLUTION
from ._result import BasinProof as BasinProof

__all__ = [
    "DEFAULT_MAX_GROWTH", "DEFAULT_POSE_REFINE", "DEFAULT_POSE_RESOLUTION", "DEFAULT_REFINE", "DEFAULT_RESOLUTION",
    "DEFAULT_T_MAX", "LABELS", "LEAVE", "REACH", "UNRESOLVED", "BasinProof", "Target", "from_reduced", "map_params",
    "pose_map", "prove_basin", "prove_pose_basin", "prove_radial_basin", "reduced_map", "to_reduced",
]
