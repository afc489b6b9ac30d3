"""Writes MAT-files with scipy.io.savemat for tests/import.rs
(`scipy_savemat_files_import_with_their_exact_values`): one plain (v5)
and one with miCOMPRESSED variables, each holding

  m  1000 x 3 float64, m[k, j] = ((7919 k + 104729 j) mod 2001 - 1000) / 64
  i  int16 vector,     i[k]    = (37 k mod 65536) - 32768
  f  float32 vector,   f[k]    = (k mod 1024 - 512) / 8
  s  a scalar (skipped by the importer: fewer than 2 elements)

Every value is exact in its type, so the test compares exactly.
Usage: python write_mat.py OUT_DIR
"""
import sys

import numpy as np
import scipy.io

out = sys.argv[1]
k = np.arange(1000)
m = np.stack([((7919 * k + 104729 * j) % 2001 - 1000) / 64.0 for j in range(3)], axis=1)
i = ((37 * np.arange(3000)) % 65536 - 32768).astype(np.int16)
f = ((np.arange(1500) % 1024 - 512) / 8.0).astype(np.float32)
for compress in (False, True):
    name = "compressed" if compress else "plain"
    scipy.io.savemat(
        f"{out}/scipy_{name}.mat",
        {"m": m, "i": i, "f": f, "s": 3.5},
        do_compression=compress,
    )
