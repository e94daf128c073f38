"""A trained fuzzy controller as one dependency-free C function, for a microcontroller.

The paper ran its learned controller in C on a 68HC11 (Section 8). ``export_c`` writes the
zero-order TSK system (even Ruspini partitions, product t-norm, centre-average output
clipped to [-1, 1]) with its sets and consequents as constants:

- ``float``: ``float NAME(const float x[N])``, in single precision;
- fixed point, for chips without an FPU: ``int32_t NAME(const int32_t x[N])`` with inputs
  and output in Q16.16 (value x 65536), memberships in Q0.15 and an ``int64_t`` sum. Its
  error against the exact output is at most ``fixed_point_error_bound(system)``.
"""

from __future__ import annotations

import re
from typing import Any

import numpy as np

from agents.fuzzy import FuzzySystem, Partition

Q_IN = 16  # fractional bits of inputs, outputs and consequents
Q_MU = 15  # fractional bits of memberships


def _system(controller: Any) -> FuzzySystem:
    if isinstance(controller, FuzzySystem):
        return controller
    if hasattr(controller, "actor_system"):
        return controller.actor_system()
    raise TypeError(f"cannot export {type(controller).__name__}: expected a FuzzySystem or a FACL")


def _check_name(name: str) -> None:
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
        raise ValueError(f"{name!r} is not a valid C identifier")


def export_c(controller: Any, name: str = "fuzzy_controller", fixed_point: bool = False) -> str:
    """C source of ``controller`` (a ``FuzzySystem`` or a ``FACL``'s actor)."""
    _check_name(name)
    system = _system(controller)
    parts: tuple[Partition, ...] = system.partitions
    n_in = len(parts)
    sizes = [p.n for p in parts]
    chi = system.consequents.reshape(-1)
    strides = [int(np.prod(sizes[i + 1 :])) for i in range(n_in)]
    lows = [p.low for p in parts]
    steps = [(p.high - p.low) / (p.n - 1) for p in parts]
    header = [
        f"/* {name}: a zero-order Takagi-Sugeno fuzzy controller exported by twocars.",
        f" * {n_in} inputs, {'x'.join(map(str, sizes))} rules, even triangular sets (the outer",
        " * ones saturate), product t-norm, centre-average output clipped to [-1, 1]. */",
    ]
    if not fixed_point:
        return "\n".join(
            [
                *header,
                f"static const float {name}_low[{n_in}] = {{{', '.join(f'{v!r}f' for v in lows)}}};",
                f"static const float {name}_inv_step[{n_in}] = {{{', '.join(f'{1 / v!r}f' for v in steps)}}};",
                f"static const int {name}_n[{n_in}] = {{{', '.join(map(str, sizes))}}};",
                f"static const int {name}_stride[{n_in}] = {{{', '.join(map(str, strides))}}};",
                f"static const float {name}_chi[{len(chi)}] = {{{', '.join(f'{float(v)!r}f' for v in chi)}}};",
                "",
                f"float {name}(const float x[{n_in}]) {{",
                f"    int cell[{n_in}]; float w[{n_in}]; float u = 0.0f; int r, i;",
                f"    for (i = 0; i < {n_in}; ++i) {{  /* the two sets that fire, weights 1 - w, w */",
                f"        float t = (x[i] - {name}_low[i]) * {name}_inv_step[i];",
                "        if (t <= 0.0f) { cell[i] = 0; w[i] = 0.0f; }",
                f"        else if (t >= {name}_n[i] - 1) {{ cell[i] = {name}_n[i] - 2; w[i] = 1.0f; }}",
                "        else { cell[i] = (int)t; w[i] = t - (float)cell[i]; }",
                "    }",
                f"    for (r = 0; r < {1 << n_in}; ++r) {{  /* the 2^N firing rules */",
                "        float phi = 1.0f; int rule = 0;",
                f"        for (i = 0; i < {n_in}; ++i) {{",
                "            int up = (r >> i) & 1;",
                "            phi *= up ? w[i] : 1.0f - w[i];",
                f"            rule += (cell[i] + up) * {name}_stride[i];",
                "        }",
                f"        u += phi * {name}_chi[rule];",
                "    }",
                "    return u < -1.0f ? -1.0f : (u > 1.0f ? 1.0f : u);",
                "}",
                "",
            ]
        )
    q = 1 << Q_IN
    low_q = [round(v * q) for v in lows]
    inv_q = [round(q / v) for v in steps]  # Q16.16 of 1 / step
    chi_q = [round(float(v) * q) for v in chi]
    return "\n".join(
        [
            *header,
            "/* Fixed point: inputs and output in Q16.16 (value x 65536), memberships in Q0.15. */",
            "#include <stdint.h>",
            f"static const int32_t {name}_low[{n_in}] = {{{', '.join(map(str, low_q))}}};",
            f"static const int32_t {name}_inv_step[{n_in}] = {{{', '.join(map(str, inv_q))}}};",
            f"static const int {name}_n[{n_in}] = {{{', '.join(map(str, sizes))}}};",
            f"static const int {name}_stride[{n_in}] = {{{', '.join(map(str, strides))}}};",
            f"static const int32_t {name}_chi[{len(chi)}] = {{{', '.join(map(str, chi_q))}}};",
            "",
            f"int32_t {name}(const int32_t x[{n_in}]) {{",
            f"    int cell[{n_in}]; int32_t w[{n_in}]; int64_t u = 0; int r, i;",
            f"    for (i = 0; i < {n_in}; ++i) {{",
            f"        int64_t t = ((int64_t)(x[i] - {name}_low[i]) * {name}_inv_step[i]) >> {Q_IN};  /* Q16.16 */",
            "        if (t <= 0) { cell[i] = 0; w[i] = 0; }",
            f"        else if (t >= ((int64_t)({name}_n[i] - 1) << {Q_IN})) {{ cell[i] = {name}_n[i] - 2; w[i] = 1 << {Q_MU}; }}",
            f"        else {{ cell[i] = (int)(t >> {Q_IN}); w[i] = (int32_t)((t & {q - 1}) >> {Q_IN - Q_MU}); }}",
            "    }",
            f"    for (r = 0; r < {1 << n_in}; ++r) {{",
            f"        int32_t phi = 1 << {Q_MU}; int rule = 0;",
            f"        for (i = 0; i < {n_in}; ++i) {{",
            "            int up = (r >> i) & 1;",
            f"            phi = (int32_t)(((int64_t)phi * (up ? w[i] : (1 << {Q_MU}) - w[i])) >> {Q_MU});",
            f"            rule += (cell[i] + up) * {name}_stride[i];",
            "        }",
            f"        u += (int64_t)phi * {name}_chi[rule];",
            "    }",
            f"    u >>= {Q_MU};",
            f"    if (u < -{q}) u = -{q};",
            f"    if (u > {q}) u = {q};",
            "    return (int32_t)u;",
            "}",
            "",
        ]
    )


def fixed_point_error_bound(controller: Any) -> float:
    """Bound on |fixed-point output - exact output|: each of the N membership weights is
    truncated by at most 2^-15 plus 2^-16 from the input, each product of N weights
    truncated N times, so each of the 2^N firing strengths is off by at most
    (2N + 1) 2^-15; the consequents are rounded by 2^-17; the final shift truncates 2^-16."""
    system = _system(controller)
    n = len(system.partitions)
    chi_max = float(np.max(np.abs(system.consequents)))
    per_phi = (2 * n + 1) * 2.0**-Q_MU
    return (1 << n) * (per_phi * chi_max + 2.0 ** -(Q_IN + 1)) + 2.0**-Q_IN
