"""B-spline basis functions, three ways (paper eq. 2-9).

- `cox_de_boor` / `cox_de_boor_derivative`: the recursion of eq. (2), one value at a
  time. Slow and obviously right: the tests' reference.
- `span_polynomials`: each basis function written as a polynomial on each knot span
  (eq. 4), its coefficients found by the same recursion applied to coefficient
  arrays (eq. 5), differentiated term by term (eq. 6) and evaluated with Horner's
  scheme (eq. 9). Polynomials are kept in the local variable t = u - u_k of their
  span, which is the paper's form shifted for better rounding.
- `basis_matrices`: dense (K, n) matrices of values and first derivatives at K
  parameters, filled from the polynomial tables once, so that a tessellation is
  a pair of matrix products per frame.
"""

from __future__ import annotations

import numpy as np


def check_knots(knots: np.ndarray, degree: int, count: int, direction: str) -> None:
    """Raise ValueError unless `knots` is a valid open knot vector for `count` control points."""
    if not 1 <= degree <= 5:
        raise ValueError(f"degree_{direction} must be 1..5, got {degree}")
    if count <= degree:
        raise ValueError(f"{direction}: {count} control points cannot carry degree {degree} (need > degree)")
    expected = count + degree + 1
    if knots.ndim != 1 or len(knots) != expected:
        raise ValueError(
            f"knots_{direction} must have {expected} values (control points {count} + degree {degree} + 1), "
            f"got {len(knots) if knots.ndim == 1 else knots.shape}"
        )
    if not np.all(np.isfinite(knots)):
        raise ValueError(f"knots_{direction} must be finite")
    if np.any(np.diff(knots) < 0):
        raise ValueError(f"knots_{direction} must be non-decreasing")
    inner = knots[degree : count + 1]
    if inner[-1] <= inner[0]:
        raise ValueError(f"knots_{direction} leave an empty domain [{inner[0]}, {inner[-1]}]")
    interior = knots[(knots > inner[0]) & (knots < inner[-1])]
    _, multiplicity = np.unique(interior, return_counts=True)
    if multiplicity.size and multiplicity.max() > degree:
        raise ValueError(f"knots_{direction}: an interior knot repeats more than degree ({degree}) times")


def clamped_uniform_knots(count: int, degree: int) -> np.ndarray:
    """Clamped knots on [0, 1] with uniform interior spans."""
    interior = np.linspace(0.0, 1.0, count - degree + 1)
    return np.concatenate([np.zeros(degree), interior, np.ones(degree)])


def periodic_knots(breakpoints: np.ndarray, degree: int) -> np.ndarray:
    """Extend one period of breakpoints b_0 < ... < b_n to the n + 2p + 1 knots of the wrapped net."""
    n = len(breakpoints) - 1
    period = breakpoints[-1] - breakpoints[0]
    steps = np.diff(breakpoints)
    index = np.arange(-degree, n + degree + 1)
    knots = np.empty(len(index))
    for k, i in enumerate(index):
        wraps, r = divmod(int(i), n)
        knots[k] = breakpoints[0] + steps[:r].sum() + wraps * period
    return knots


# -- eq. (2): the recursion, one value at a time ---------------------------------------


def _ratio(num: float, den: float) -> float:
    return num / den if den != 0.0 else 0.0


def cox_de_boor(knots: np.ndarray, i: int, degree: int, u: float, domain_end: float) -> float:
    """N_{i,degree}(u) by the recursion; the last non-empty span also owns its right end."""
    if degree == 0:
        if knots[i] <= u < knots[i + 1]:
            return 1.0
        return 1.0 if u == domain_end and knots[i] < knots[i + 1] == domain_end else 0.0
    left = _ratio(u - knots[i], knots[i + degree] - knots[i])
    right = _ratio(knots[i + degree + 1] - u, knots[i + degree + 1] - knots[i + 1])
    value = 0.0
    if left:
        value += left * cox_de_boor(knots, i, degree - 1, u, domain_end)
    if right:
        value += right * cox_de_boor(knots, i + 1, degree - 1, u, domain_end)
    return value


def cox_de_boor_derivative(knots: np.ndarray, i: int, degree: int, u: float, domain_end: float) -> float:
    """dN_{i,degree}/du from the two degree-1 lower functions."""
    a = _ratio(degree, knots[i + degree] - knots[i]) * cox_de_boor(knots, i, degree - 1, u, domain_end)
    b = _ratio(degree, knots[i + degree + 1] - knots[i + 1]) * cox_de_boor(
        knots, i + 1, degree - 1, u, domain_end
    )
    return a - b


# -- eq. (4)-(6), (9): polynomial form per span ---------------------------------------


def span_polynomials(knots: np.ndarray, degree: int, span: int) -> np.ndarray:
    """(degree+1, degree+1) coefficients: row r is N_{span-degree+r} on [u_span, u_span+1),
    column q the coefficient of t**q with t = u - u_span (eq. 4, built by eq. 5)."""
    p, k = degree, span
    origin = knots[k]
    polys = {k: np.zeros(p + 1)}
    polys[k][0] = 1.0
    for d in range(1, p + 1):
        new: dict[int, np.ndarray] = {}
        for i in range(k - d, k + 1):
            acc = np.zeros(p + 1)
            lower = polys.get(i)
            if lower is not None:
                den = knots[i + d] - knots[i]
                if den != 0.0:
                    # (t + origin - u_i) / den * lower
                    acc += (origin - knots[i]) / den * lower
                    acc[1:] += lower[:-1] / den
            upper = polys.get(i + 1)
            if upper is not None:
                den = knots[i + d + 1] - knots[i + 1]
                if den != 0.0:
                    # (u_{i+d+1} - origin - t) / den * upper
                    acc += (knots[i + d + 1] - origin) / den * upper
                    acc[1:] -= upper[:-1] / den
            new[i] = acc
        polys = new
    return np.stack([polys[i] for i in range(k - p, k + 1)])


def polynomial_tables(knots: np.ndarray, degree: int, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients of every span (count+1-degree spans from u_p) and of their derivatives (eq. 6)."""
    spans = range(degree, count)
    values = np.zeros((count, degree + 1, degree + 1))
    for k in spans:
        if knots[k + 1] > knots[k]:
            values[k] = span_polynomials(knots, degree, k)
    powers = np.arange(1, degree + 1)
    derivs = np.zeros_like(values)
    derivs[..., :-1] = values[..., 1:] * powers
    return values, derivs


def find_spans(knots: np.ndarray, degree: int, count: int, u: np.ndarray) -> np.ndarray:
    """Index k with u_k <= u < u_k+1 for each u (the domain's end belongs to the last span)."""
    spans = np.searchsorted(knots, u, side="right") - 1
    return np.clip(spans, degree, count - 1)


def horner(coefficients: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Evaluate polynomials (..., q) at t (broadcast over leading axes) by Horner's scheme (eq. 9)."""
    result = np.broadcast_to(coefficients[..., -1], np.broadcast_shapes(coefficients.shape[:-1], t.shape))
    result = result.copy()
    for q in range(coefficients.shape[-1] - 2, -1, -1):
        result *= t
        result += coefficients[..., q]
    return result


def local_basis(
    knots: np.ndarray, degree: int, count: int, u: np.ndarray, tables: tuple[np.ndarray, np.ndarray]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For parameters u (K,): spans (K,), the degree+1 non-zero values and derivatives (K, degree+1)."""
    u = np.asarray(u, dtype=np.float64)
    spans = find_spans(knots, degree, count, u)
    t = (u - knots[spans])[:, None]
    values = horner(tables[0][spans], t)
    derivs = horner(tables[1][spans], t)
    return spans, values, derivs


def basis_matrices(
    knots: np.ndarray, degree: int, count: int, u: np.ndarray, fold: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Dense (K, count - fold) basis and derivative matrices at u.

    `fold` > 0 wraps the last `fold` columns onto the first ones: the basis of a
    periodic net whose last `fold` control points repeat its first.
    """
    tables = polynomial_tables(knots, degree, count)
    spans, values, derivs = local_basis(knots, degree, count, u, tables)
    width = count - fold
    rows = np.repeat(np.arange(len(spans)), degree + 1)
    cols = (
        ((spans[:, None] - degree + np.arange(degree + 1)) % width).ravel()
        if fold
        else (spans[:, None] - degree + np.arange(degree + 1)).ravel()
    )
    value_matrix = np.zeros((len(spans), width))
    deriv_matrix = np.zeros((len(spans), width))
    np.add.at(value_matrix, (rows, cols), values.ravel())
    np.add.at(deriv_matrix, (rows, cols), derivs.ravel())
    return value_matrix, deriv_matrix
