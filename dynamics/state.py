"""The 13-element 6DOF state vector by name: where each quantity sits in ``s``.

``s`` = position NED from the pad (m), body-frame velocity (m/s), attitude quaternion
body to NED (scalar first), body rates (rad/s). Plain int constants and slices, so the
hot path indexes as fast as with literals.
"""

N, E, D = 0, 1, 2  # position north, east, down of the pad (m)
U, V, W = 3, 4, 5  # body-frame velocity (m/s)
Q0, Q1, Q2, Q3 = 6, 7, 8, 9  # attitude quaternion, body to NED, scalar first
P, Q, R = 10, 11, 12  # body roll, pitch, yaw rate (rad/s)
SIZE = 13

POSITION = slice(N, D + 1)
VELOCITY = slice(U, W + 1)
QUATERNION = slice(Q0, Q3 + 1)
RATES = slice(P, R + 1)

NAMES = ["n", "e", "d", "u", "v", "w", "q0", "q1", "q2", "q3", "p", "q", "r"]
