"""The one numba configuration of the cores' compiled inner loops (GASSOM, patches).

fastmath without the finite-math flags, so a NaN or inf input stays visible instead of being
assumed away; numpy's error model (x / 0 = inf) spares the zero-division checks that keep loops
from vectorising; the GIL released, so other threads of a process run alongside; compiled code
cached beside the sources (first use compiles, about a second per module).
"""

from numba import njit

__all__ = ["FASTMATH_KEEPING_NAN_INF", "jit"]

FASTMATH_KEEPING_NAN_INF = {"nsz", "arcp", "contract", "afn", "reassoc"}
jit = njit(cache=True, nogil=True, error_model="numpy", fastmath=FASTMATH_KEEPING_NAN_INF)
