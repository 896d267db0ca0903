"""The demo's "Three dimensions" section: the helix and the dive on the 3-D design plant.

Both scenarios fly governed by the 3-D design (docs/design-3d.md) and without a governor, on the
3-D design plant; the governed folders (``helix/``, ``dive/``) hold the files of a ``refgov
simulate`` run, their figures drawn with the ungoverned twin. The section's numbers are read off
the flights, nothing is copied from elsewhere.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from refgov.base.errors import ConfigError
from refgov.base.formatting import markdown_table
from refgov.io.cache import CacheSetting
from refgov.quadrotor.parameters import QuadrotorParameters

__all__ = ["DEMO_3D_SCENARIOS", "three_d_section"]

#: The 3-D scenarios the demo flies.
DEMO_3D_SCENARIOS: tuple[str, ...] = ("helix", "dive")

_COLUMNS = (
    ("violations", "violating samples", "{}"),
    ("min_rotor_thrust_N", "T min [N]", "{:.3f}"),
    ("max_rotor_thrust_N", "T max [N]", "{:.3f}"),
    ("max_tilt_deg", "max tilt [deg]", "{:.1f}"),
    ("max_altitude_error_m", "max altitude error [m]", "{:.3f}"),
    ("rms_altitude_error_m", "rms altitude error [m]", "{:.3f}"),
    ("governor_active_fraction", "governor active", "{:.2f}"),
    ("rg_step_us_median", "step median [us]", "{:.1f}"),
)


def three_d_section(params: QuadrotorParameters, out: Path, *, cache: CacheSetting = None,
                    lifting: str = "minimal") -> str:
    """Fly :data:`DEMO_3D_SCENARIOS` governed and not; write the governed runs below ``out``
    and return the section's markdown.

    Parameters
    ----------
    params : QuadrotorParameters
    out : Path
        The demo's folder (``<scenario>/`` is written below it).
    cache : None, bool or path
        The 3-D design's disk cache.
    lifting : {"minimal", "full"}, default "minimal"

    Returns
    -------
    str
        The markdown; a vehicle the 3-D design does not take (torques quadratic in the state)
        gets one sentence saying why instead.
    """
    from refgov.jobs.runs import design_sets_3d, run_scenario, write_run

    try:
        design = design_sets_3d(params, lifting, cache=cache)
    except ConfigError as exc:
        return f"## Three dimensions\n\nNot flown: {exc}\n"
    rows: list[dict[str, Any]] = []
    figures = []
    for name in DEMO_3D_SCENARIOS:
        run = run_scenario(name, params, design=design, lifting=lifting, cache=cache)
        write_run(run, out / name)
        assert run.ungoverned is not None
        free = {**run.ungoverned.summary_metrics(), "rg_step_us_median": None}  # no governor ran
        rows.append({"scenario": name, "governor": "none", **free})
        rows.append({"scenario": name, "governor": run.summary["governor"], **run.summary})
        figures += [f"![{name} path]({name}/figures/path_3d.png)",
                    f"![{name} altitude]({name}/figures/altitude.png)",
                    f"![{name} constraints]({name}/figures/constraints.png)"]
    table = markdown_table((("scenario", "scenario"), ("governor", "governor")), _COLUMNS, rows)
    z = design.Z
    return "\n".join([
        "## Three dimensions",
        "",
        "The helix (the paper's circle climbing at 1 m/s, then descending) and the dive (the "
        "circle while diving at 4 m/s) on the 3-D design plant, governed by the 3-D design: "
        "the vertical channel in the paper's style, one kappa for `v_lon, v_lat, v_zr`, the "
        "thrust axis's tilt and the collective `|mu|` in the rows (docs/design-3d.md). "
        f"Its O_inf,Z: {z.rows} rows over {z.dim} lifted coordinates, t* {z.t_star}"
        + (" (from the cache)." if design.from_cache else f", {z.seconds:.1f} s."),
        "",
        table,
        "",
        "Violating samples, without governor against governed: "
        + "; ".join(f"{a['scenario']} {a['violations']} against {b['violations']}"
                    for a, b in zip(rows[::2], rows[1::2]))
        + ". The altitude error is what the governor gives up where the envelope binds.",
        "",
        *figures,
        "",
    ])
