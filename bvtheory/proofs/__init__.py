"""The basin prover: the compiled interval engine, adaptive subdivision, the targets and the driver.

Private modules; the public face is :func:`bvtheory.prove_basin`.
"""
