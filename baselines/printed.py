"""The observer and controller gains printed in Section 6 of Shen, Zhang and Yi (2021).

Stacked with a leading mode axis (mode 1 of the paper is index 0). They are kept for reproduction only:

* ``PRINTED_L`` (2, 2, 5): the disturbance-observer gains L_1, L_2 of Theorem 1. Only their first four
  columns act in the error dynamics (7) (ERRATA 3); they are so small that the observer is nearly open
  loop (ERRATA 14).
* ``PRINTED_K`` (2, 1, 5): the controller gains K_1, K_2 of Theorem 3/4. With the printed convention
  ``u1 = +K_i x_bar`` (16) the loop diverges; with ``u1 = -K_i x_bar`` it is mean-square stable
  (ERRATA 13). ``PRINTED_SIGN`` is the sign that makes them work in our ``u1 = +K x_bar`` convention:
  use ``PRINTED_SIGN * PRINTED_K``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["PRINTED_K", "PRINTED_L", "PRINTED_SIGN"]

PRINTED_L = np.array(
    [
        [[0.0, -0.0697, 0.0027, 0.0771, 0.0003], [0.0, 0.0014, -0.0001, -0.0015, 0.0]],
        [[0.0, -0.0663, 0.0028, 0.0741, 0.0], [0.0, 0.0033, -0.0001, -0.0037, 0.0]],
    ]
)
PRINTED_L.setflags(write=False)

PRINTED_K = np.array(
    [
        [[-1.2344, -5.7755, -1.3298, -4.1037, -0.7188]],
        [[-0.9829, -4.9555, -1.2187, -1.1060, -0.5233]],
    ]
)
PRINTED_K.setflags(write=False)

# u1 = PRINTED_SIGN * PRINTED_K @ x_bar is the mean-square-stable reading (ERRATA 13).
PRINTED_SIGN = -1.0
