"""Compiled numba kernels over the flat model buffers (see robodyn.model.layout).

Kernels know nothing of names, files or errors: public wrappers validate and reshape, kernels
compute. Every kernel takes a batch (leading axis N) and is allocation-free per body.
"""
