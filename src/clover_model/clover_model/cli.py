"""`clover model ...`: the paper's dynamical model from the command line (jump, sweep, plots, fit)."""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from clover_msgs_py.cli import run_alone

from . import optimize as opt
from .dynamics import MECHANICS
from .equilibria import find_equilibria, standing_angle
from .errors import ParameterError
from .fit import fit_friction_many
from .jump import simulate_jump
from .params import DYADS, Params, load_params, parse_assignment, unit
from .sweep import sweep


def _common(parser: argparse.ArgumentParser, mechanics: bool = True) -> None:
    """--params/--set (and --mechanics) shared by every subcommand."""
    parser.add_argument('--params', metavar='FILE', help='parameter YAML (default: the demonstrator)')
    parser.add_argument('--set', metavar='NAME=VALUE', action='append', default=[], dest='overrides',
                        help='override one parameter (SI units), repeatable')
    if mechanics:
        parser.add_argument('--mechanics', choices=MECHANICS, default='paper',
                            help="'paper' (default, reproduces the published numbers) or 'exact'")


def _params(args) -> Params:
    """Load --params and apply --set overrides."""
    overrides = dict(parse_assignment(s) for s in args.overrides)
    return load_params(args.params, overrides)


def _print_json(obj) -> None:
    print(json.dumps(obj, indent=2, sort_keys=False))


def cmd_jump(args) -> int:
    """Simulate one jump and print its figures."""
    r = simulate_jump(_params(args), args.mechanics)
    if args.json:
        _print_json(r.summary())
        return 0
    print(f'mechanics     {r.mechanics} (per dyad; robot = {DYADS} dyads)')
    print(f'E_P           {r.E_P:.4f} J      (one band; robot {r.E_P_robot:.4f} J)')
    print(f'push_time     {1e3 * r.push_time:.1f} ms')
    print(f'v0            {r.v0:.4f} m/s')
    print(f'E_K           {r.E_K:.4f} J      (robot {r.E_K_robot:.4f} J)')
    print(f'efficiency    {100 * r.efficiency:.2f} %')
    print(f'flight_time   {1e3 * r.flight_time:.1f} ms')
    print(f'apex          {r.apex:.4f} m')
    return 0


def cmd_sweep(args) -> int:
    """Efficiency vs one parameter (Fig. 7)."""
    params = _params(args)
    if args.steps < 2:
        raise ParameterError(f'--steps must be at least 2, got {args.steps}')
    if not (math.isfinite(args.start) and math.isfinite(args.stop)):
        raise ParameterError('--from and --to must be finite')
    values = [args.start + (args.stop - args.start) * i / (args.steps - 1) for i in range(args.steps)]
    show = args.progress or sys.stderr.isatty()

    def progress(done: int, total: int) -> None:
        print(f'\rsweep {args.name}: {done}/{total}', end='' if done < total else '\n',
              file=sys.stderr, flush=True)
    result = sweep(params, args.name, values, args.mechanics, progress if show else None)
    if args.plot:
        from . import plots
        plots.plot_sweep(result, args.plot, unit(args.name))
    if args.json:
        _print_json(result.to_dict() | {'mechanics': args.mechanics, 'params': params.to_dict()})
    else:
        print(f'{args.name + " [" + unit(args.name) + "]":>16}  efficiency      v0    push_time')
        for row in result.to_dict()['rows']:
            if row['efficiency'] is None:
                print(f'{row["value"]:16.6g}  no jump: {row["error"]}')
            else:
                print(f'{row["value"]:16.6g}  {100 * row["efficiency"]:8.2f} %  {row["v0"]:6.3f} m/s'
                      f'  {1e3 * row["push_time"]:6.1f} ms')
    if args.plot:
        print(f'wrote {args.plot}', file=sys.stderr)
    return 0


def cmd_portrait(args) -> int:
    """Phase portrait, damped and undamped (Fig. 6)."""
    params = _params(args)
    from . import plots
    plots.plot_portrait(params, args.plot, args.mechanics)
    for e in find_equilibria(params, args.mechanics):
        print(f'{e.kind:6s} theta = {e.theta:.4f} rad  h = {e.h:.4f} m')
    print(f'wrote {args.plot}', file=sys.stderr)
    return 0


def cmd_curves(args) -> int:
    """Kinematic curves of the damped jump and of the undamped one (Fig. 5/8)."""
    params = _params(args)
    results = [simulate_jump(params, args.mechanics)]
    if params.mu_c > 0:
        results.append(simulate_jump(params.replace(mu_c=0.0), args.mechanics))
    if args.plot:
        from . import plots
        plots.plot_curves(results, args.plot)
        print(f'wrote {args.plot}', file=sys.stderr)
    if args.json:
        _print_json([{'mu_c': r.params.mu_c, 'push_time': r.push_time, 'v0': r.v0,
                      **{k: getattr(r.curves, k).tolist()
                         for k in ('t', 'theta', 'h', 'hdot', 'hddot', 'F_N', 'F_y')}}
                     for r in results])
    else:
        for r in results:
            print(f'mu_c = {r.params.mu_c:.5g} N m: push_time {1e3 * r.push_time:.1f} ms, '
                  f'v0 {r.v0:.4f} m/s, h\' max {r.curves.hdot.max():.4f} m/s')
        if len(results) == 2:
            print(f'take-off time difference damped - undamped: '
                  f'{1e3 * (results[0].push_time - results[1].push_time):.1f} ms')
    return 0


def cmd_fit_friction(args) -> int:
    """mu_c that reproduces measured times of flight."""
    params = _params(args)
    s = fit_friction_many(params, args.flight_time, args.mechanics)
    if args.json:
        _print_json({
            'flight_time': s.mean.flight_time, 'mu_c': s.mean.mu_c, 'v0': s.mean.v0,
            'efficiency': s.mean.efficiency, 'push_time': s.mean.push_time,
            'n': len(s.fits), 'flight_time_std': s.flight_time_std, 'mu_c_std': s.mu_c_std,
            'efficiency_std': s.efficiency_std, 'excluded': list(s.excluded),
            'reachable': list(s.reachable), 'mechanics': args.mechanics,
            'fits': [f.__dict__ for f in s.fits]})
        return 0
    m = s.mean
    print(f'flight time {1e3 * m.flight_time:.1f} ms -> mu_c = {m.mu_c:.5g} N m '
          f'(v0 {m.v0:.4f} m/s, efficiency {100 * m.efficiency:.2f} %, push_time {1e3 * m.push_time:.1f} ms)')
    if len(s.fits) > 1:
        print(f'{len(s.fits) + len(s.excluded)} flight times ({len(s.fits)} fitted), spread {1e3 * s.flight_time_std:.1f} ms -> '
              f'mu_c spread {s.mu_c_std:.3g} N m, efficiency spread {100 * s.efficiency_std:.2f} pp')
    if s.excluded:
        lo, hi = s.reachable
        print(f'excluded {len(s.excluded)} flight time(s) outside the model\'s reachable range '
              f'{1e3 * lo:.1f}..{1e3 * hi:.1f} ms: {", ".join(f"{t:g}" for t in s.excluded)}')
    return 0


def cmd_equilibria(args) -> int:
    """Rest points of the linkage and their type."""
    params = _params(args)
    eqs = find_equilibria(params, args.mechanics)
    if args.json:
        _print_json({'equilibria': [{'theta': e.theta, 'h': e.h, 'kind': e.kind} for e in eqs],
                     'standing_angle': standing_angle(params, args.mechanics)})
    else:
        for e in eqs:
            print(f'{e.kind:6s} theta = {e.theta:.4f} rad  h = {e.h:.4f} m')
    return 0


def _optimum_text(o) -> list[str]:
    """Human-readable report of one Optimum."""
    d = o.to_dict()
    pb = o.problem
    obj = pb.objective

    def fig(ev: dict) -> str:
        if ev['efficiency'] is None:
            return f'no jump ({ev["error"]})'
        return (f'efficiency {100 * ev["efficiency"]:6.2f} %  apex {ev["apex"]:.4f} m  '
                f'v0 {ev["v0"]:.3f} m/s  E_P {ev["E_P"]:.4f} J')
    tag = 'damped' if pb.damped else 'undamped'
    lines = [f'== {obj}, {pb.mechanics} mechanics, {tag} (seed {o.seed}: {o.agree}/{o.starts} '
             f'starts agree, {o.evaluations} jumps simulated)',
             f'demonstrator  {fig(d["baseline"])}',
             f'optimum       {fig(d["optimum"])}',
             f'  with mu_c   {fig(d["optimum_damped"])}  (demonstrator: '
             f'{fig(d["baseline_damped"])})']
    g = d['gain']
    if g is not None:
        lines.append(f'gain          {100 * g:+.2f} pp' if obj == 'efficiency' else
                     f'gain          {g:+.4f} m')
    des = d['design']
    lines.append(f'design        a {1e3 * des["a"]:.2f} mm, c {1e3 * des["c"]:.2f} mm, theta0 '
                 f'{des["theta0"]:.4f} rad, l0 {1e3 * des["l0"]:.2f} mm, A0 {1e6 * des["A0"]:.2f} mm^2 '
                 f'= {des["n_bands"]} x {1e6 * des["strip"]:.2f} mm^2, m1 {1e3 * des["m1"]:.2f} g')
    m, mb = d['measures'], d['baseline_measures']
    lines.append(f'measures      latch {m["latch_force"]:.3f} N (demo {mb["latch_force"]:.3f}), winding '
                 f'{m["winding_force"]:.3f} N ({mb["winding_force"]:.3f}), max '
                 f'stretch {m["max_strain"]:.3f} ({mb["max_strain"]:.3f}), prestretch '
                 f'{m["prestretch"]:.3f} ({mb["prestretch"]:.3f}), release torque '
                 f'{1e3 * m["release_torque"]:.2f} mN m ({1e3 * mb["release_torque"]:.2f})')
    shown = {k: v for k, v in d['constraints'].items() if k != 'apex' or pb.limits.apex_min > 0}
    lines.append('margins       ' + ', '.join(f'{k} {v:+.4f}' for k, v in shown.items()))
    lines.append(f'active        {", ".join(o.active) or "none"}')
    return lines


def cmd_optimize(args) -> int:
    """Band and geometry that maximise efficiency or apex under the builder's limits."""
    base = _params(args)
    mechs = MECHANICS if args.mechanics == 'both' else (args.mechanics,)
    if args.write_params and len(mechs) > 1:
        raise ParameterError('--write-params needs one --mechanics (paper or exact), not both')
    results = []
    for mech in mechs:
        pb = opt.make_problem(base, args.objective, mech, args.damped, args.bound, args.limit)
        results.append(opt.optimize(pb, seed=args.seed, starts=args.starts, screen=args.screen))
    if args.plot:
        from . import plots
        for o in results:
            path = Path(args.plot)
            if len(results) > 1:
                path = path.with_name(f'{path.stem}_{o.problem.mechanics}{path.suffix}')
            plots.plot_sensitivity(o, opt.sensitivity(o), path)
            print(f'wrote {path}', file=sys.stderr)
    if args.write_params:
        text = opt.params_yaml(results[0])
        try:
            with open(args.write_params, 'w', encoding='utf-8') as fh:
                fh.write(text)
        except OSError as exc:
            raise ParameterError(f'cannot write {args.write_params}: {exc.strerror or exc}') from None
        print(f'wrote {args.write_params}', file=sys.stderr)
    if args.json:
        _print_json([o.to_dict() for o in results] if len(results) > 1 else results[0].to_dict())
        return 0
    for o in results:
        print('\n'.join(_optimum_text(o)))
    return 0


def register(subparsers) -> None:
    """Add `clover model` and its subcommands to the clover CLI."""
    model = subparsers.add_parser('model', help="the paper's dynamical model (jump, sweep, fit...)",
                                  description="The CLOVER paper's dynamical model; figures per dyad.")
    sub = model.add_subparsers(dest='model_command', metavar='SUBCOMMAND', required=True)

    p = sub.add_parser('jump', help='simulate one jump: E_P, take-off, v0, E_K, efficiency, flight')
    _common(p)
    p.add_argument('--json', action='store_true', help='print JSON (SI units, efficiency 0..1)')
    p.set_defaults(func=cmd_jump)

    p = sub.add_parser('sweep', help='efficiency vs one parameter (Fig. 7)')
    p.add_argument('name', help='parameter to sweep (paper symbol, e.g. m5, theta0, g)')
    p.add_argument('--from', dest='start', type=float, required=True, help='first value (SI)')
    p.add_argument('--to', dest='stop', type=float, required=True, help='last value (SI)')
    p.add_argument('--steps', type=int, required=True, help='number of values, >= 2')
    p.add_argument('--json', action='store_true')
    p.add_argument('--plot', metavar='PNG')
    p.add_argument('--progress', action='store_true', help='show progress on stderr even if not a tty')
    _common(p)
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser('portrait', help='phase portrait, damped and undamped (Fig. 6)')
    p.add_argument('--plot', metavar='PNG', required=True)
    _common(p)
    p.set_defaults(func=cmd_portrait)

    p = sub.add_parser('curves', help='kinematic curves of a jump (Fig. 5/8)')
    p.add_argument('--plot', metavar='PNG')
    p.add_argument('--json', action='store_true')
    _common(p)
    p.set_defaults(func=cmd_curves)

    p = sub.add_parser('fit-friction', help='identify mu_c from measured times of flight')
    p.add_argument('--flight-time', type=float, nargs='+', required=True, metavar='T',
                   help='measured time(s) of flight [s]')
    p.add_argument('--json', action='store_true')
    _common(p)
    p.set_defaults(func=cmd_fit_friction)

    p = sub.add_parser('optimize', help='band and geometry for the best efficiency or apex',
                       description='Choose the band (cross-section, cut length, strips) and the '
                       'geometry (a, c, theta0) that maximise the undamped efficiency or apex under '
                       'builder limits; seeded Sobol screening + SLSQP (docs/optimize.md).')
    p.add_argument('--objective', choices=('efficiency', 'apex'), default='efficiency')
    p.add_argument('--bound', action='append', default=[], metavar='NAME=LO:HI',
                   help='design range (SI): a, c, theta0, l0, strip, n_bands, m1, prestretch; '
                   'NAME=V fixes it; repeatable')
    p.add_argument('--limit', action='append', default=[], metavar='NAME=VALUE',
                   help='builder limit: latch_force_max [N], winding_force_max [N], strain_max, release_tolerance [rad], '
                   'release_factor, apex_min [m]; repeatable')
    p.add_argument('--damped', action='store_true',
                   help='optimise the jump with the joints\' friction mu_c (default: undamped)')
    p.add_argument('--seed', type=int, default=1, help='seed of the Sobol screening (default 1)')
    p.add_argument('--starts', type=int, default=4, help='SLSQP starts (default 4)')
    p.add_argument('--screen', type=int, default=128, help='screened designs (default 128)')
    p.add_argument('--json', action='store_true')
    p.add_argument('--plot', metavar='PNG', help='sensitivity plot around the optimum')
    p.add_argument('--write-params', metavar='YAML', help='write the optimum as a parameter file')
    p.add_argument('--params', metavar='FILE', help='base parameter YAML (default: the demonstrator)')
    p.add_argument('--set', metavar='NAME=VALUE', action='append', default=[], dest='overrides',
                   help='override one base parameter (SI units), repeatable')
    p.add_argument('--mechanics', choices=MECHANICS + ('both',), default='paper')
    p.set_defaults(func=cmd_optimize)

    p = sub.add_parser('equilibria', help='rest points and their type (saddle / centre)')
    p.add_argument('--json', action='store_true')
    _common(p)
    p.set_defaults(func=cmd_equilibria)


if __name__ == '__main__':
    sys.exit(run_alone(register, 'model'))
