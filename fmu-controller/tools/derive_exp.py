#!/usr/bin/env python3
"""Derives the constants of `fmu-controller/src/exp.rs` from the mathematics.

Run from the repository root (Python 3.8+, standard library only, offline):

    python3 fmu-controller/tools/derive_exp.py          # print the constants
    python3 fmu-controller/tools/derive_exp.py --write  # rewrite exp_constants.txt
    python3 fmu-controller/tools/derive_exp.py --check  # compare with exp_constants.txt

The output (`exp_constants.txt` next to this script) is what the unit test
`exp::tests::constants_are_the_derivation` compares the Rust constants with, bit for bit.

What is derived (all arithmetic in `decimal` with 80 significant digits, `Decimal.exp` and
`Decimal.ln` are correctly rounded there; doubles are rounded from those exact-enough values
with `float(str)`, which rounds correctly):

* `LOG2_E = 1/ln 2` and the Cody–Waite split `ln 2 = LN2_HI + LN2_LO`: `LN2_HI` is ln 2 rounded
  to 42 significant bits (11 trailing zero bits, so `k·LN2_HI` is exact for |k| < 2^11),
  `LN2_LO` the rest rounded to a double.
* The polynomial `e^r ≈ 1 + r + r²·(C[0] + C[1]·r + … + C[D]·r^D)` on |r| ≤ ln2/2 (plus a
  margin for the rounding of k): the minimax fit of the *relative* error, found with the Remez
  exchange algorithm on the weighted problem "approximate (e^r − 1 − r)/r² by a polynomial of
  degree D with weight r²/e^r" (the weight vanishes only at r = 0, where the error does too, so
  the alternation theorem applies on the reference points, which stay away from 0).
  C0 is fixed at 1/2 (what the free fit rounds to, and what the kernel needs exactly) and the
  others refitted, then rounded to doubles; the error of the rounded polynomial is measured on a dense grid (printed as
  `# max relative error`).
"""

import argparse
import decimal
import math
import pathlib
import struct
import sys
from decimal import Decimal

decimal.getcontext().prec = 80
D = Decimal

#: Degree of P: e^r ≈ 1 + r + r²·P(r) has total degree DEGREE + 2.
DEGREE = 10
#: Significant bits of LN2_HI.
LN2_HI_BITS = 42

LN2 = D(2).ln()
#: The reduced argument is |r| ≤ ln2/2 · (1 + 2^-30): `k = round(x·LOG2_E)` with a rounded
#: LOG2_E can leave |x/ln2 − k| above 1/2 by up to about |x|·2^-54 ≤ 2^-44.
HALF_WIDTH = LN2 / 2 * (1 + D(2) ** -30)


def bits(x: float) -> int:
    return struct.unpack("<Q", struct.pack("<d", x))[0]


def to_double(x: Decimal) -> float:
    return float(str(x))


def round_to_bits(x: Decimal, nbits: int) -> Decimal:
    """x rounded to nbits significant bits (nearest), exactly."""
    e = math.floor(math.log2(abs(float(x))))
    q = D(2) ** (e - nbits + 1)
    return (x / q).to_integral_value(rounding=decimal.ROUND_HALF_EVEN) * q


def solve(a, b):
    """Gaussian elimination with partial pivoting (Decimal)."""
    n = len(b)
    m = [row[:] + [bb] for row, bb in zip(a, b)]
    for col in range(n):
        piv = max(range(col, n), key=lambda i: abs(m[i][col]))
        m[col], m[piv] = m[piv], m[col]
        for i in range(col + 1, n):
            f = m[i][col] / m[col][col]
            for j in range(col, n + 1):
                m[i][j] -= f * m[col][j]
    x = [D(0)] * n
    for i in reversed(range(n)):
        s = m[i][n] - sum(m[i][j] * x[j] for j in range(i + 1, n))
        x[i] = s / m[i][i]
    return x


def sign(r):
    return 1 if r >= 0 else -1


def poly_p(c, r):
    acc = D(0)
    for ci in reversed(c):
        acc = acc * r + ci
    return acc


def rel_err(c, r):
    """(1 + r + r²·P(r) − e^r) / e^r."""
    e = r.exp()
    return (1 + r + r * r * poly_p(c, r) - e) / e


def remez(degree, a, fixed=(), start=None, iterations=30):
    """Minimax P of the given degree whose first coefficients are `fixed` (exact values).

    Returns the coefficients, the error level and the final reference points. `start` is a
    reference to begin with (default: Chebyshev-like points, kept off r = 0, where the weight
    vanishes); with one more point than needed, the one nearest 0 is dropped.
    """
    nf = len(fixed)
    n = degree + 2 - nf  # unknowns: the free coefficients and the level E
    if start is None:
        pts = [a * D(math.cos(math.pi * (n - 1 - j + 0.5) / n)) for j in range(n)]
        pts = [p if abs(p) > a / 1000 else a / 1000 for p in pts]
    else:
        pts = list(start)
        while len(pts) > n:
            pts.remove(min(pts, key=abs))
    grid_n = 2000
    grid = [a * (2 * D(i) / grid_n - 1) for i in range(grid_n + 1)]
    for _ in range(iterations):
        rows, rhs = [], []
        for j, r in enumerate(pts):
            e = r.exp()
            # The weight r^(nf+2)/e^r changes sign at 0 when nf is odd: alternation is of the
            # error times that sign (the error of the Haar problem with weight |r|^(nf+2)/e^r).
            sgn = sign(r) ** nf
            # (1 + r + r²·P(r) − e^r)/e^r = (−1)^j·E  ⇔  r²·P(r)/e^r − (−1)^j·E = (e^r − 1 − r)/e^r
            rows.append([r ** (i + 2) / e for i in range(nf, degree + 1)] + [-((-1) ** j) * sgn])
            known = sum(ci * r ** (i + 2) for i, ci in enumerate(fixed))
            rhs.append((e - 1 - r - known) / e)
        sol = solve(rows, rhs)
        c, level = list(fixed) + sol[:-1], sol[-1]
        # New reference: the extrema of the error between its sign changes.
        errs = [rel_err(c, r) * sign(r) ** nf for r in grid]
        ext = []
        i = 0
        while i < len(grid):
            j = i
            positive = errs[i] >= 0
            best = i
            while j < len(grid) and (errs[j] >= 0) == positive:
                if abs(errs[j]) > abs(errs[best]):
                    best = j
                j += 1
            ext.append(best)
            i = j
        # Refine each extremum by golden-section search on |err| in its grid neighbourhood.
        step = 2 * a / grid_n
        refined = []
        for k in ext:
            lo = max(grid[k] - step, -a)
            hi = min(grid[k] + step, a)
            refined.append(golden_max(lambda r: abs(rel_err(c, r)), lo, hi))
        # Keep n alternating extrema, dropping the smallest ones at the ends if there are more.
        while len(refined) > n:
            if abs(rel_err(c, refined[0])) < abs(rel_err(c, refined[-1])):
                refined.pop(0)
            else:
                refined.pop()
        if len(refined) < n:
            raise RuntimeError(f"Remez: only {len(refined)} extrema for {n} unknowns")
        vals = [abs(rel_err(c, r)) for r in refined]
        pts = refined
        if max(vals) / min(vals) - 1 < D("1e-12"):
            return c, abs(level), pts
    raise RuntimeError("Remez did not converge")


def golden_max(f, lo, hi, iters=60):
    g = (D(5).sqrt() - 1) / 2
    x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
    f1, f2 = f(x1), f(x2)
    for _ in range(iters):
        if f1 < f2:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + g * (hi - lo)
            f2 = f(x2)
        else:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - g * (hi - lo)
            f1 = f(x1)
    # The endpoints of the interval may be the extremum (r = ±a).
    cands = [lo, hi, (lo + hi) / 2]
    return max(cands, key=f)


def derive():
    lines = []
    log2e = to_double(1 / LN2)
    ln2_hi = round_to_bits(LN2, LN2_HI_BITS)
    ln2_hi_f = to_double(ln2_hi)
    assert D(ln2_hi_f) == ln2_hi, "LN2_HI must be a double exactly"
    ln2_lo_f = to_double(LN2 - ln2_hi)
    lines.append(("LOG2_E", log2e))
    lines.append(("LN2_HI", ln2_hi_f))
    lines.append(("LN2_LO", ln2_lo_f))
    # The kernel needs C0 = 1/2 exactly (it adds r²/2 without rounding error). The free fit has
    # C0 = 1/2 − tiny: fix C0 = 1/2 and refit the others to it, then round them to nearest.
    # (The rounding of C1 then dominates the error: 2^-60; refitting C2… to a rounded C1 would
    # have to cancel δ·r³ with r⁴·q(r), which the alternation method cannot do near r = 0.)
    c, _, pts = remez(DEGREE, HALF_WIDTH)
    assert to_double(c[0]) == 0.5
    c, level, _ = remez(DEGREE, HALF_WIDTH, fixed=[D("0.5")], start=pts)
    cf = [to_double(ci) for ci in c]
    for i, ci in enumerate(cf):
        lines.append((f"C{i}", ci))
    # Error of the polynomial with the rounded coefficients, in exact arithmetic.
    cd = [D(ci) for ci in cf]
    m = 20000
    worst = max(abs(rel_err(cd, HALF_WIDTH * (2 * D(i) / m - 1))) for i in range(m + 1))
    out = [
        "# Constants of fmu-controller/src/exp.rs, written by fmu-controller/tools/derive_exp.py.",
        "# name, IEEE-754 bits, value (shortest round-trip decimal)",
    ]
    for name, v in lines:
        out.append(f"{name} 0x{bits(v):016x} {v!r}")
    out.append(f"# polynomial: degree {DEGREE + 2} (P of degree {DEGREE}) on |r| <= {float(HALF_WIDTH)!r}")
    out.append(f"# minimax relative error (C0 = 1/2, exact others): 2^{math.log2(float(level)):.2f}")
    out.append(f"# max relative error (rounded coefficients, 20001 points): 2^{math.log2(float(worst)):.2f}")
    return "\n".join(out) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="rewrite exp_constants.txt")
    ap.add_argument("--check", action="store_true", help="compare with exp_constants.txt")
    args = ap.parse_args()
    path = pathlib.Path(__file__).with_name("exp_constants.txt")
    text = derive()
    if args.write:
        path.write_text(text)
    elif args.check:
        if path.read_text() != text:
            sys.exit(f"{path} differs from the derivation")
        print(f"{path}: matches the derivation")
    else:
        sys.stdout.write(text)


if __name__ == "__main__":
    main()
