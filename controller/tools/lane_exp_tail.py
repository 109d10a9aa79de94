#!/usr/bin/env python3
"""The coefficients of `TAIL` in controller/src/fuzzy/lane_exp.rs.

P9(r) interpolates (e^r - 1 - r) / r^2 at the 10 Chebyshev nodes of |r| <= ln2/2 (widened by
1e-4 for the rounding of the reduction), in 60-digit decimal arithmetic; the Vandermonde system
is solved exactly in fractions. Prints the coefficients (rounded to f64) and the largest relative
error of 1 + r + r^2 P9(r) against e^r on a grid of the interval. Standard library only:
`python3 controller/tools/lane_exp_tail.py`.
"""
from decimal import Decimal as D, getcontext
from fractions import Fraction as F

getcontext().prec = 60
DEGREE = 9
HALF_WIDTH = D(2).ln() / 2 * D("1.0001")
PI = D("3.14159265358979323846264338327950288419716939937510582097494459")


def tail(r):
    return D(1) / 2 if r == 0 else (r.exp() - 1 - r) / (r * r)


def cos(x):
    s, t, k = D(1), D(1), 0
    while abs(t) > D(10) ** -65:
        k += 2
        t = -t * x * x / (k * (k - 1))
        s += t
    return s


def solve(a, b):
    n = len(b)
    for c in range(n):
        p = max(range(c, n), key=lambda r: abs(a[r][c]))
        a[c], a[p], b[c], b[p] = a[p], a[c], b[p], b[c]
        for r in range(n):
            if r != c and a[r][c] != 0:
                f = a[r][c] / a[c][c]
                a[r] = [x - f * y for x, y in zip(a[r], a[c])]
                b[r] -= f * b[c]
    return [b[i] / a[i][i] for i in range(n)]


def main():
    n = DEGREE + 1
    nodes = [HALF_WIDTH * cos((2 * j + 1) * PI / (2 * n)) for j in range(n)]
    a = [[F(x) ** k for k in range(n)] for x in nodes]
    coefficients = [float(c) for c in solve(a, [F(tail(x)) for x in nodes])]
    for k, c in enumerate(coefficients):
        print(f"c[{k}] = {c!r}")
    worst = D(0)
    for i in range(-2000, 2001):
        r = HALF_WIDTH * i / 2000
        p = sum(D(c) * r**k for k, c in enumerate(coefficients) if k) + D(coefficients[0])
        worst = max(worst, abs(p - tail(r)) * r * r / r.exp())
    print(f"largest relative error of exp: {float(worst):.3g}")


if __name__ == "__main__":
    main()
