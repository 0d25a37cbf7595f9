"""Basin certificates and their independent checker.

A certificate is what ``BasinProof.save`` writes (:mod:`bvtheory.proofs`): a JSON file of claims
and an NPZ of cell arrays (:func:`read_certificate`; the format in docs/proofs.md).
``bv.verify_certificate`` (:func:`verify_certificate`) re-verifies every claim in python-flint's
``arb`` ball arithmetic, from the certificate's vehicle and the symbolic model
(:mod:`bvtheory.model`) alone: :func:`check_radial_certificate` for (r, alpha) certificates,
:func:`check_pose_certificate` for pose ones.

**Independence.** Nothing in this package imports the prover (:mod:`bvtheory.proofs`, its NumPy
interval engine or its maps): a bug there cannot make a wrong certificate pass here.
``tests/test_architecture.py`` enforces it (docs/architecture.md, "The proof layer").

The modules: ``_arb`` (sympy to arb), ``_connection_table`` (enclosures of F and F'),
``_radial_map`` and ``_pose_map`` (the maps in arb), ``_format`` (reading a certificate),
``_report`` (:class:`CertificateCheck`), ``_radial_checker``, ``_pose_checker`` and
``_pose_target_checker`` (the checks), ``_verify`` (the entry point).
"""

from ._arb import PRECISION as PRECISION
from ._arb import compile_arb as compile_arb
from ._format import FORMAT as FORMAT
from ._format import VERSION as VERSION
from ._format import read_certificate as read_certificate
from ._pose_checker import check_pose_certificate as check_pose_certificate
from ._radial_checker import check_radial_certificate as check_radial_certificate
from ._report import DEFAULT_SAMPLE as DEFAULT_SAMPLE
from ._report import CertificateCheck as CertificateCheck
from ._verify import verify_certificate as verify_certificate

__all__ = [
    "DEFAULT_SAMPLE", "FORMAT", "PRECISION", "VERSION", "CertificateCheck", "check_pose_certificate",
    "check_radial_certificate", "compile_arb", "read_certificate", "verify_certificate",
]
