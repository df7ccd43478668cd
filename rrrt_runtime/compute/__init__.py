"""Compiled evaluation: batches of CasADi functions built to C and cached, vectorised kernels, C drivers."""
