"""``xxbot robot``: print the design, or save it as an editable robot file."""

from __future__ import annotations

import math
from pathlib import Path

import click

from xxbot.cli.common import get_robot, output_file, robot_option
from xxbot.description.robot import ARM_PIVOT_NAME, SPRING_BODIES, Robot

#: Table 1 of the paper: what each component is.
COMPONENTS: dict[str, str] = {
    "W1": "drive sprocket (centre A)", "W2": "idler", "W3": "ground wheel (front swing arm)",
    "W4": "ground wheel (front bogie, front)", "W5": "ground wheel (front bogie, rear)",
    "W6": "ground wheel (rear bogie, front)", "W7": "ground wheel (rear bogie, rear)",
    "W8": "ground wheel (rear swing arm)",
    "SF": "subframe (carries the payload)", "FSA": "front swing arm",
    "BFF": "bogie arm front-front", "BFR": "bogie arm front-rear",
    "BRF": "bogie arm rear-front", "BRR": "bogie arm rear-rear",
    "RSA": "rear swing arm",
    "S1": "spring-damper, front X-bogie", "S2": "spring-damper, rear swing arm (tensioner)",
    "S3": "spring-damper, front swing arm", "S4": "spring-damper, rear X-bogie",
}


def _pt(p: tuple[float, float] | None) -> str:
    return "-" if p is None else f"({p[0] * 1e3:7.1f}, {p[1] * 1e3:7.1f})"


def describe(robot: Robot) -> str:
    """The text printed by ``xxbot robot`` (mm, deg, kg, N)."""
    from xxbot.description.validation import track_length_range, wheel_clearance

    rng = track_length_range(robot)
    clear = wheel_clearance(robot)
    where = ", ".join(f"{k} {v}" for k, v in clear.corner.items())
    lines = [f"{robot.name}" + (f" - {robot.description}" if robot.description else ""),
             "frame: subframe at the design configuration, origin at the sprocket centre A, "
             "X forward, Z up; mm",
             "",
             f"total mass        {robot.mass:.2f} kg (weight {robot.weight:.1f} N, "
             f"g = {robot.gravity:g} m/s^2)",
             f"overall length    {robot.overall_length() * 1e3:.1f} mm (wheel extremities, "
             "design configuration)",
             f"track             nominal length {robot.track.nominal_length * 1e3:.3f} mm; "
             f"belt around the wheels at the design configuration {rng.design * 1e3:.3f} mm",
             f"                  reachable by the suspension {rng.shortest * 1e3:.1f} .. "
             f"{rng.longest * 1e3:.1f} mm (springs at their stops)",
             f"                  width {robot.track.width * 1e3:g} mm, thickness "
             f"{robot.track.thickness * 1e3:g} mm, mass {robot.track.mass:g} kg, grousers "
             f"{robot.track.grouser_height * 1e3:g} mm every {robot.track.grouser_pitch * 1e3:g}"
             " mm",
             f"wheel clearance   {clear.gap * 1e3:.1f} mm at least between the rims "
             f"({clear.wheels[0]}-{clear.wheels[1]}, springs {where})"
             + ("  WARNING: the wheels touch before the bump stops" if clear.gap < 0 else ""),
             "",
             "bodies            mass_kg  cog_mm               pivot_mm             "
             "design_angle_deg"]
    for b in robot.bodies:
        piv = "-" if b.pivot is None else f"{ARM_PIVOT_NAME[b.name]} {_pt(b.pivot)}"
        ang = "-" if b.pivot is None else f"{math.degrees(b.design_angle):9.3f}"
        lines.append(f"  {b.name:<4} {COMPONENTS[b.name]:<31.31} {b.mass:6.2f}  {_pt(b.cog)}  "
                     f"{piv:<20} {ang}")
    lines += ["", "wheels            body  center_mm            radius_mm"]
    for w in robot.wheels:
        lines.append(f"  {w.name:<3} {COMPONENTS[w.name]:<34.34} {w.body:<4}  {_pt(w.center)}"
                     f"  {w.radius * 1e3:6.1f}")
    lines += ["", "springs (eq. 10, compression positive)              design  range [min, max]"
                  "    preload  stiffness   force@design  damping"]
    for s in robot.springs:
        a, b = SPRING_BODIES[s.name]
        L = s.design_length
        lines.append(
            f"  {s.name} {COMPONENTS[s.name]:<41.41} {a}-{b:<4} {L * 1e3:6.1f}  "
            f"[{s.min_length * 1e3:5.1f}, {s.max_length * 1e3:5.1f}] mm  {s.preload:6.0f} N  "
            f"{s.stiffness * 1e-3:6.2f} N/mm  {float(s.force(L)):7.1f} N     "
            f"{s.damping:g} N s/m")
    lines += ["", "pivots            " + "  ".join(f"{k} {_pt(v)}" for k, v in
                                                 robot.pivots().items())]
    return "\n".join(lines)


@click.command()
@robot_option
@click.option("--save", "save", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write the design as an editable robot file (TOML) instead of printing it.")
def robot(robot_file: Path | None, save: Path | None) -> None:
    """Print the robot design (or save it as an editable robot file)."""
    r = get_robot(robot_file)
    if save is not None:
        from xxbot.description.io import save_robot

        output_file(save, "--save")
        save_robot(r, save)
        click.echo(f"wrote {save}")
        return
    click.echo(describe(r))
