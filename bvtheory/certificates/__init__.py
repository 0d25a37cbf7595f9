"""Basin certificates: the format and the independent checker.

A certificate is what ``BasinProof.save`` writes (:mod:`bvtheory.proofs`): a JSON file of claims
and an NPZ of arrays beside it (docs/certificates.md). ``bv.verify_certificate``
(:func:`verify_certificate`) re-derives every claim: from the certificate's vehicle and the
symbolic model (:mod:`bvtheory.model`) it builds its own map, evaluates it in its own arithmetic
(IEEE intervals with outward rounding and FLINT's arb for the elementary functions, compiled; or
python-flint), and checks every step claim of every labelled cell, the tiling, the graph and
ranks, the target and the fractions.

**Independence.** Nothing in this package imports the prover (:mod:`bvtheory.proofs`, its interval
engines or its maps): a bug there cannot make a wrong certificate pass here.
``tests/test_architecture.py`` enforces it (docs/architecture.md, "The proof layer").

The modules: ``_format_v2`` / ``_format_v1`` (the formats: fields, arrays, limits, digests, the
hypotheses, reading and writing), ``_interval_forms`` (the checker's own maps), ``_tapes``
(straight-line programs), ``_balls`` and ``_ball_map`` (python-flint), ``_compiled`` (the same
programs as C), ``_step_claims`` (one step claim), ``_own_images`` (k-step images of cells, for
version 1), ``_leaves`` (tiling and lookup), ``_targets`` and ``_pose_v2`` (the targets, the pose
measure), ``_fractions``, ``_checker_v2`` / ``_checker_v1`` (the runs), ``_report``
(:class:`CertificateCheck`), ``_verify`` (the entry point); ``_arb``, ``_connection_table`` and
``_pose_target_checker`` (python-flint programs and the rest-curve target's re-proof, which the
local stability proof of :mod:`bvtheory.stability` uses too).
"""

from ._arb import PRECISION as PRECISION
from ._arb import compile_arb as compile_arb
from ._format_v2 import FORMAT as FORMAT
from ._format_v2 import VERSION as VERSION
from ._format_v2 import CertificateError as CertificateError
from ._report import CertificateCheck as CertificateCheck
from ._verify import EXIT_STATUS as EXIT_STATUS
from ._verify import verify_certificate as verify_certificate

__all__ = ["EXIT_STATUS", "FORMAT", "PRECISION", "VERSION", "CertificateCheck", "CertificateError", "compile_arb",
           "verify_certificate"]
