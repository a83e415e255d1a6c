#!/usr/bin/env python3
"""Derives the constants and the table of `controller/src/exp.rs` from the mathematics.

Run from the repository root (Python 3.8+, standard library only, offline):

    python3 controller/tools/derive_exp.py          # print the constants and the table
    python3 controller/tools/derive_exp.py --write  # rewrite exp_constants.txt, exp_table.rs
    python3 controller/tools/derive_exp.py --check  # compare with both files

The outputs (next to this script): `exp_constants.txt`, which the unit test
`exp::tests::constants_are_the_derivation` compares the Rust constants with bit for bit, and
`exp_table.rs`, the table that `exp.rs` includes (the unit test
`exp::tests::table_is_two_to_the_j_over_64` re-checks it independently in double-double
arithmetic).

What is derived (all arithmetic in `decimal` with 80 significant digits, `Decimal.exp` and
`Decimal.ln` are correctly rounded there; doubles are rounded from those exact-enough values
with `float(str)`, which rounds correctly), for the reduction `x = n·ln2/N + r`, N = 64:

* `INV_STEP = N/ln 2` and the Cody–Waite split `ln2/N = STEP_HI + STEP_LO`: `STEP_HI` is ln2/N
  rounded to 36 significant bits (17 trailing zero bits, so `n·STEP_HI` is exact for
  |n| < 2^17), `STEP_LO` the rest rounded to a double.
* The table `2^(j/N) = T_HI[j] + T_LO[j]`, j = 0…N−1: `T_HI` the double nearest, `T_LO` the
  rest rounded.
* The polynomial `e^r ≈ 1 + r + r²·(C[0] + C[1]·r + … + C[4]·r⁴)` on |r| ≤ ln2/(2N)
  (plus a margin for the rounding of n): the minimax fit of the *relative* error, found with
  the Remez exchange algorithm on the weighted problem "approximate (e^r − 1 − r)/r² by a
  polynomial with weight r²/e^r", with C0 fixed at 1/2 (see `derive`); the coefficients are
  then rounded to doubles and the error of the rounded polynomial measured on a dense grid
  (printed as `# max relative error`).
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

#: The table has N = 2^TABLE_BITS entries 2^(j/N).
TABLE_BITS = 6
#: Degree of P: e^r ≈ 1 + r + r²·P(r) has total degree DEGREE + 2.
DEGREE = 4
#: Significant bits of STEP_HI: n·STEP_HI is exact for |n| < 2^17 (|x| < 746 gives |n| < 68 900).
STEP_HI_BITS = 36

LN2 = D(2).ln()
#: The reduced argument is |r| ≤ ln2/(2N) · (1 + 2^-30): `n = round(x·INV_STEP)` with a rounded
#: INV_STEP can leave |x·N/ln2 − n| above 1/2 by up to about |x|·N/ln2·2^-53 ≤ 2^-36.
HALF_WIDTH = LN2 / (2 << TABLE_BITS) * (1 + D(2) ** -30)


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
        # Drop the tiny extrema (near r = 0 the weight makes the error vanish, and its sign may
        # flip there), then merge neighbours of the same sign, keeping the larger.
        top = max(abs(errs[k]) for k in ext)
        merged = []
        for k in (k for k in ext if abs(errs[k]) >= top / 10):
            if merged and (errs[merged[-1]] >= 0) == (errs[k] >= 0):
                if abs(errs[k]) > abs(errs[merged[-1]]):
                    merged[-1] = k
            else:
                merged.append(k)
        ext = merged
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


def dd_table(bits_j):
    """T_HI[j] = 2^(j/N) rounded to a double and T_LO[j] = the rest rounded, j = 0…N−1."""
    hi, lo = [], []
    for j in range(1 << bits_j):
        t = (LN2 * j / (1 << bits_j)).exp()  # 2^(j/N), 80 digits
        t_hi = to_double(t)
        hi.append(t_hi)
        lo.append(to_double(t - D(t_hi)))
    return hi, lo


def derive():
    """The text of exp_constants.txt and of exp_table.rs."""
    lines = []
    n = 1 << TABLE_BITS
    inv_step = to_double(n / LN2)
    step = LN2 / n
    step_hi = round_to_bits(step, STEP_HI_BITS)
    step_hi_f = to_double(step_hi)
    assert D(step_hi_f) == step_hi, "STEP_HI must be a double exactly"
    step_lo_f = to_double(step - step_hi)
    lines.append(("INV_STEP", inv_step))
    lines.append(("STEP_HI", step_hi_f))
    lines.append(("STEP_LO", step_lo_f))
    # C0 is fixed at 1/2 (the Taylor value): the fit's error, 2^-70.3, is far below the
    # kernel's other errors either way. The start: m Chebyshev points, the one nearest 0 dropped.
    m = DEGREE + 2
    start = [HALF_WIDTH * D(math.cos(math.pi * (m - 1 - j + 0.5) / m)) for j in range(m)]
    c, level, _ = remez(DEGREE, HALF_WIDTH, fixed=[D("0.5")], start=start)
    cf = [to_double(ci) for ci in c]
    for i, ci in enumerate(cf):
        lines.append((f"C{i}", ci))
    # Error of the polynomial with the rounded coefficients, in exact arithmetic.
    cd = [D(ci) for ci in cf]
    grid = 20000
    worst = max(abs(rel_err(cd, HALF_WIDTH * (2 * D(i) / grid - 1))) for i in range(grid + 1))
    out = [
        "# Constants of controller/src/exp.rs, written by controller/tools/derive_exp.py.",
        "# name, IEEE-754 bits, value (shortest round-trip decimal)",
    ]
    for name, v in lines:
        out.append(f"{name} 0x{bits(v):016x} {v!r}")
    out.append(f"# polynomial: degree {DEGREE + 2} (P of degree {DEGREE}) on |r| <= {float(HALF_WIDTH)!r}")
    out.append(f"# minimax relative error (C0 = 1/2, exact others): 2^{math.log2(float(level)):.2f}")
    out.append(f"# max relative error (rounded coefficients, {grid + 1} points): 2^{math.log2(float(worst)):.2f}")
    hi, lo = dd_table(TABLE_BITS)
    rs = [
        "// Generated by controller/tools/derive_exp.py --write; do not edit.",
        f"/// `2^(j/{n})` rounded to a double, `j = 0, 1, …, {n - 1}` (80-digit `decimal`).",
        f"const T_HI: [f64; {n}] = [",
    ]
    rs += [f"    f64::from_bits(0x{bits(v):016x}), // {v!r}" for v in hi]
    rs += [
        "];",
        f"/// `2^(j/{n}) − T_HI[j]` rounded to a double: `T_HI + T_LO` is `2^(j/{n})` to about 2⁻¹⁰⁶.",
        f"const T_LO: [f64; {n}] = [",
    ]
    rs += [f"    f64::from_bits(0x{bits(v):016x}), // {v!r}" for v in lo]
    rs.append("];")
    return "\n".join(out) + "\n", "\n".join(rs) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="rewrite exp_constants.txt")
    ap.add_argument("--check", action="store_true", help="compare with exp_constants.txt")
    args = ap.parse_args()
    here = pathlib.Path(__file__)
    outputs = dict(zip((here.with_name("exp_constants.txt"), here.with_name("exp_table.rs")), derive()))
    for path, text in outputs.items():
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
