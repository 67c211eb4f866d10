"""``tbm-sim``: run scenarios on the embedded runner, list them, analyse and plot bags.

    tbm-sim run SCENARIO [--controller NAME] [--out DIR] [--set key=value ...] [--overwrite]
    tbm-sim scenarios | controllers [--params]
    tbm-sim analyze BAG [--json]
    tbm-sim plot BAG [--out PNG]

A user mistake prints one line ``tbm-sim: error: ...`` and exits with status 2.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

from tbm_thrust_control.spec import InputError, describe
from tbm_thrust_sim.analysis import bag_analysis as analysis
from tbm_thrust_sim.bags import bag, interrupts, runinfo

# The runners, plant, controllers and plots are imported by the commands that use them:
# importing them all takes ~2 s (numba, scipy, matplotlib), longer than `tbm-sim analyze`
# of an hour-long bag itself (README, "Reading bags").


def _cmd_run(args: argparse.Namespace) -> int:
    from tbm_thrust_sim import api
    out = Path(args.out) if args.out else Path('runs') / f'{args.scenario}-{args.controller}'
    result = api.run_scenario(args.scenario, args.controller, out,
                              attitude_controller=args.attitude_controller, sets=args.set or [],
                              overwrite=args.overwrite, argv=sys.argv,
                              progress=not args.quiet, sensors=args.sensors, seed=args.seed,
                              strict=args.strict, swaps=args.swap or [],
                              steering=args.steering, alignment=args.alignment)
    print(f'bag:      {result.bag}')
    print(f'run.json: {result.run_json}')
    for text in result.warnings:
        print(f'tbm-sim: warning: {text}', file=sys.stderr)
    if result.violations:
        kinds = ', '.join(v['kind'] for v in result.violations)
        print(f'tbm-sim: warning: status {result.status}: the run left the model ({kinds}); '
              f'run.json lists the first violation of each kind', file=sys.stderr)
    return {'complete': 0, 'complete-with-violations': 0, 'stopped-on-violation': 3}.get(
        result.status, 130)


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from tbm_thrust_sim.scenarios import catalog as scenarios
    listing: list[scenarios.Scenario | scenarios.ShieldScenario] = [
        *scenarios.SCENARIOS.values(), *scenarios.SHIELD_SCENARIOS.values()]
    for s in listing:
        print(f'{s.name:30} {s.duration:6.0f} s  {s.description}  [{s.source}]')
    from tbm_thrust_sim.scenarios import drive
    for d in drive.DRIVES.values():
        print(f'{d.name:30} {d.duration:6.0f} s  {d.description}  [{d.source}; alignment '
              f'{d.alignment}]')
    return 0


def _cmd_controllers(args: argparse.Namespace) -> int:
    from tbm_thrust_control import registry
    from tbm_thrust_control.params import ZoneParams
    from tbm_thrust_sim.plant.health import HealthParams
    from tbm_thrust_sim.plant.sensors import SensorParams
    from tbm_thrust_sim.running.zone_runner import RunParams
    from tbm_thrust_sim.scenarios import catalog as scenarios
    for name, entry in sorted(registry.ZONE_CONTROLLERS.items()):
        print(f'{name:12} {entry.summary}')
        if args.params:
            for key, default, unit, doc in registry.parameters(name):
                print(f'    {key:28} {default:<12g} {unit:28} {doc}')
    if args.params:
        print('plant parameters (--set plant.<name>=...)')
        for key, default, unit, doc in describe(ZoneParams, 'plant.'):
            print(f'    {key:28} {default:<12g} {unit:28} {doc}')
        print('runner parameters (--set run.<name>=...)')
        for key, default, unit, doc in describe(RunParams, 'run.'):
            print(f'    {key:28} {default:<12g} {unit:28} {doc}')
        from tbm_thrust_control.allocation import AllocationParams
        from tbm_thrust_control.estimators.attitude_fusion import FusionParams
        from tbm_thrust_sim.plant.attitude import AttitudeParams
        from tbm_thrust_sim.running.shield_runner import LoadEstimateParams
        groups = (('shield body and soil (shield scenarios; --set attitude.<name>=...)',
                   AttitudeParams, 'attitude.'),
                  ('allocation (--set allocation.<name>=...)', AllocationParams, 'allocation.'),
                  ('load estimate (--set allocation.<name>=...)', LoadEstimateParams,
                   'allocation.'),
                  ('fused attitude estimator (zones-mode shield scenarios and drives; the '
                   "sensor preset's defaults beneath; --set fusion.<name>=...)", FusionParams,
                   'fusion.'),
                  ('stratified ground (shield scenarios; --set ground.<name>=...)',
                   scenarios.GroundParams, 'ground.'),
                  ('health monitor tolerances (--set health.<name>=...)', HealthParams,
                   'health.'),
                  ("sensors, ideal preset (--sensors NAME, then --set sensors.<name>=...)",
                   SensorParams, 'sensors.'),
                  ("the controllers' nominal model (--set nominal.<name>=...; default: the "
                   'plant, as configured)', ZoneParams, 'nominal.'))
        from tbm_thrust_control.attitude_loop import DERIVED
        from tbm_thrust_control.params import NOT_NOMINAL
        hidden = {*(f'allocation.{n}' for n in DERIVED), *(f'nominal.{n}' for n in NOT_NOMINAL)}
        for title, cls, prefix in groups:
            print(title)
            for key, default, unit, doc in describe(cls, prefix):
                if key not in hidden:  # taken from elsewhere / not modelled: not settable
                    print(f'    {key:28} {default:<12g} {unit:28} {doc}')
    for name, entry in sorted(registry.ATTITUDE_CONTROLLERS.items()):
        print(f'attitude {name:8} {entry.summary}')
        if args.params:
            for key, default, unit, doc in describe(entry.defaults, 'attitude_controller.'):
                print(f'    {key:28} {default:<12g} {unit:28} {doc}')
    from tbm_thrust_control.laws import steering
    for name, sentry in sorted(steering.STEERING.items()):
        print(f'steering {name:9} {sentry.summary}')
        if args.params:
            for key, default, unit, doc in steering.parameters(name):
                print(f'    {key:28} {default:<12g} {unit:28} {doc}')
    if args.params:
        from tbm_thrust_sim.scenarios.drive import DriveParams
        from tbm_thrust_sim.scenarios.guidance import GuidanceParams
        drive_groups: tuple[tuple[str, type, str], ...] = (
            ("drives (--set drive.<name>=...; the class defaults, each drive has its own "
             'start station, rings and offsets)', DriveParams, 'drive.'),
            ('guidance system and tolerance bands (--set guidance.<name>=...)',
             GuidanceParams, 'guidance.'))
        for title, dcls, prefix in drive_groups:
            print(title)
            for key, default, unit, doc in describe(dcls, prefix):
                print(f'    {key:28} {default:<12g} {unit:28} {doc}')
    return 0


def _cmd_analyze(args: argparse.Namespace) -> int:
    path = bag.bag_file(Path(args.bag))
    shield = analysis.is_shield_bag(path, allow_truncated=args.allow_truncated)
    result = (analysis.analyze_shield(path, allow_truncated=args.allow_truncated) if shield
              else analysis.analyze(path, allow_truncated=args.allow_truncated))
    if result['truncated']:
        print(f'tbm-sim: warning: {result["bag"]} is truncated; metrics cover the readable '
              'part', file=sys.stderr)
    if result.get('note'):
        print(f'tbm-sim: warning: {result["bag"]}: {result["note"]}', file=sys.stderr)
    if '/tbm/guidance' in bag.bag_topics(path, allow_truncated=args.allow_truncated):
        from tbm_thrust_sim.analysis import steering_metrics
        warn, alarm, segment = steering_metrics.bands_of(path.parent)
        result['guidance'] = steering_metrics.summarize(
            path, warn, alarm, segment, allow_truncated=args.allow_truncated)
    run = runinfo.read_status(path.parent)
    result['run'] = run
    if run is not None and run['status'] != 'complete':
        why = {'died': 'its writer is gone without a word (killed?); the bag ends there',
               'running': 'the run is still going; the bag is incomplete',
               'interrupted': 'the run was interrupted',
               'complete-with-violations': 'the run left the model: '
               + ', '.join(v['kind'] for v in run['violations']),
               'stopped-on-violation': 'stopped at a violation: '
               + ', '.join(v['kind'] for v in run['violations'])}.get(run['status'], '')
        print(f'tbm-sim: warning: {run["run_json"]} status {run["status"]}'
              + (f' at t = {run["t_reached"]:g} s' if run.get('t_reached') is not None
                 else '') + (f': {why}' if why else ''), file=sys.stderr)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(analysis.format_shield(result) if shield else analysis.format_table(result))
        if 'guidance' in result:
            from tbm_thrust_sim.analysis import steering_metrics
            print(steering_metrics.format_summary(result['guidance']))
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from tbm_thrust_sim import api
    written = api.plot_bag(Path(args.bag), Path(args.out) if args.out else None,
                           allow_truncated=args.allow_truncated,
                           warn=lambda text: print(f'tbm-sim: warning: {text}',
                                                   file=sys.stderr))
    for path in written:
        print(f'plot: {path}')
    return 0


def _cmd_montecarlo(args: argparse.Namespace) -> int:
    from tbm_thrust_control import registry
    from tbm_thrust_sim.scenarios import catalog as scenarios
    from tbm_thrust_sim.scenarios.drive import DRIVES
    from tbm_thrust_sim.sweeps import montecarlo, montecarlo_shield
    if args.scenario in DRIVES:
        raise InputError(f'montecarlo {args.scenario}: a drive (not swept); allowed: '
                         + ', '.join(sorted([*scenarios.SCENARIOS, *scenarios.SHIELD_SCENARIOS])))
    out = Path(args.out) if args.out else Path('runs') / f'mc-{args.scenario}-{args.controller}'
    if args.scenario not in scenarios.SHIELD_SCENARIOS:
        registry.attitude_entry(args.attitude_controller)  # unused by zone sweeps; no typo
    if args.scenario in scenarios.SHIELD_SCENARIOS:
        path = montecarlo_shield.run_montecarlo_shield(
            args.scenario, args.controller, args.attitude_controller, args.runs,
            args.vary or [], args.seed, out, sets=args.set or [], overwrite=args.overwrite,
            sensors=args.sensors, scheduler=args.scheduler, resume=args.resume,
            log=lambda line: print(line, file=sys.stderr))
    else:
        if args.resume:
            raise InputError('--resume: for shield scenarios (a zone sweep is one batch)')
        path = montecarlo.run_montecarlo(args.scenario, args.controller, args.runs,
                                         args.vary or [], args.seed, out, sets=args.set or [],
                                         overwrite=args.overwrite, sensors=args.sensors,
                                         scheduler=args.scheduler)
    print(f'summary: {path}')
    print(f'runs:    {path.with_name("runs.csv")}')
    print(f'plot:    {path.with_suffix(".png")}')
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from tbm_thrust_sim import api

    def log(line: str) -> None:
        print(line, file=sys.stderr)

    if args.paper == 'paper-000' and args.duration is not None:
        raise InputError('--duration: only for paper-001 (paper-000 runs the tables\' '
                         'scenarios as they are)')
    if args.duration is not None and not 10.0 <= args.duration <= 1e5:
        raise InputError(f'--duration {args.duration:g}: allowed 10 .. 100000 s (shorter '
                         'runs are too short to judge a band)')

    if args.paper == 'steering' and args.duration is not None:
        raise InputError('--duration: only for paper-001 (the steering report runs whole '
                         'rings)')
    from tbm_thrust_sim.running import outdir
    api.prepare_report_dir(Path(args.out), args.overwrite)
    with outdir.released(Path(args.out)):  # the lock and its file go when the report ends
        if args.paper == 'steering':
            from tbm_thrust_sim.reports import steering as report_steering
            path = report_steering.build(Path(args.out), log=log)
        elif args.paper == 'paper-000':
            from tbm_thrust_sim.reports import paper000 as report_paper000
            path = report_paper000.build(Path(args.out), log=log)
        else:
            from tbm_thrust_sim.reports import paper001 as report_paper001
            path = report_paper001.build(Path(args.out), duration=args.duration, log=log)
    print(f'report: {path}')
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: ``tbm-sim: error: ...`` naming the item, exit 2 (no
    usage dump); the sub-commands' parsers are of this class too."""

    def error(self, message: str) -> NoReturn:
        where = f' (see {self.prog} --help)'
        if message.startswith('unrecognized arguments'):
            message = message.replace('unrecognized arguments', 'unknown option or argument')
        self.exit(2, f'tbm-sim: error: {message}{where}\n')


def _glue_negative(argv: Sequence[str]) -> list[str]:
    """``--swap -1=asmc`` -> ``--swap=-1=asmc``: argparse takes a value starting with '-'
    for an option; glued, the swap's own check names the negative time."""
    out: list[str] = []
    items = list(argv)
    i = 0
    while i < len(items):
        if items[i] in ('--swap', '--set', '--vary') and i + 1 < len(items) \
                and items[i + 1].startswith('-') and not items[i + 1].startswith('--'):
            out.append(f'{items[i]}={items[i + 1]}')
            i += 2
            continue
        out.append(items[i])
        i += 1
    return out


def _whole(text: str) -> int:
    """An argparse type: a whole number (``--runs 2.5`` names the value)."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a whole number') from None


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``tbm-sim``."""
    parser = _Parser(prog='tbm-sim', description=__doc__.split('\n')[0])
    sub = parser.add_subparsers(dest='command', required=True)
    run = sub.add_parser('run', help='run a scenario on the embedded runner, write a bag')
    run.add_argument('scenario', help='scenario name (see `tbm-sim scenarios`)')
    run.add_argument('--controller', default='pid', help='zone controller (default: pid)')
    run.add_argument('--attitude-controller', default='smc',
                     help='attitude controller of shield scenarios (default: smc)')
    run.add_argument('--steering', default=None,
                     help='steering controller of drives: lookahead (default) or none '
                     '(docs/STEERING.md)')
    run.add_argument('--alignment', metavar='FILE',
                     help="drives: the designed tunnel axis from FILE (YAML or JSON, "
                     "docs/STEERING.md) instead of the drive's own; drive.start_station on it")
    run.add_argument('--out', help='run directory (default: runs/SCENARIO-CONTROLLER)')
    run.add_argument('--set', action='append', metavar='KEY=VALUE',
                     help='override plant.<p>, controller.<p>, run.<p>, sensors.<p> (the '
                     "sensor models) or nominal.<p> (the controllers' model of the plant; "
                     'default: the plant) (repeatable)')
    run.add_argument('--sensors', default='ideal',
                     help='sensor preset: ideal (exact readings every step, the papers) or '
                     'realistic (datasheet noise, resolution, delay, rates; docs/MODEL.md)')
    run.add_argument('--seed', type=_whole, default=0,
                     help='seed of the sensor noise (recorded in run.json; default 0)')
    run.add_argument('--overwrite', action='store_true',
                     help='replace a run already in --out')
    run.add_argument('--swap', action='append', metavar='T=CONTROLLER',
                     help='hand over to CONTROLLER at T s, bumplessly (repeatable; shield '
                          'scenarios: T=zone:CONTROLLER or T=attitude:CONTROLLER)')
    run.add_argument('--quiet', action='store_true', help='no progress line')
    run.add_argument('--strict', action='store_true',
                     help='stop at the first violation of a physical invariant (exit 3)')
    run.set_defaults(func=_cmd_run)
    sc = sub.add_parser('scenarios', help='list scenarios')
    sc.set_defaults(func=_cmd_scenarios)
    co = sub.add_parser('controllers', help='list zone controllers')
    co.add_argument('--params', action='store_true', help='also list every parameter')
    co.set_defaults(func=_cmd_controllers)
    an = sub.add_parser('analyze', help='metrics of a bag (file or run directory)')
    an.add_argument('bag')
    an.add_argument('--json', action='store_true', help='print JSON instead of a table')
    an.add_argument('--allow-truncated', action='store_true',
                    help='analyse the readable part of a truncated bag (with a warning)')
    an.set_defaults(func=_cmd_analyze)
    pl = sub.add_parser('plot', help='PNG like seed 000 Fig. 5 from a bag')
    pl.add_argument('bag')
    pl.add_argument('--out', help='PNG path (default: beside the bag)')
    pl.add_argument('--allow-truncated', action='store_true',
                    help='plot the readable part of a truncated bag')
    pl.set_defaults(func=_cmd_plot)
    mc = sub.add_parser('montecarlo', help='N runs with varied plant, shield and ground')
    mc.add_argument('scenario')
    mc.add_argument('--controller', default='pid')
    mc.add_argument('--attitude-controller', default='smc',
                    help='shield scenarios: the attitude controller (default smc)')
    mc.add_argument('--runs', type=_whole, default=100)
    mc.add_argument('--vary', action='append', metavar='plant.P=±20%|ground.b=±10%',
                    help='zone scenarios: plant.<name>, ground.<a|b|df_amplitude>; shield '
                         'scenarios: plant.<name>, attitude.<name>, ground.<a_scale|b_top|...>')
    mc.add_argument('--seed', type=_whole, default=0,
                    help='seed of the parameter draws and the sensor noise')
    mc.add_argument('--sensors', default='ideal', help='sensor preset (ideal, realistic)')
    mc.add_argument('--out', help='result directory (default: runs/mc-SCENARIO-CONTROLLER)')
    mc.add_argument('--set', action='append', metavar='KEY=VALUE')
    mc.add_argument('--overwrite', action='store_true',
                    help='replace a Monte Carlo result already in --out')
    mc.add_argument('--resume', action='store_true',
                    help='shield scenarios: continue an interrupted sweep in --out (the '
                         'members it finished are kept; same arguments required)')
    mc.add_argument('--scheduler', metavar='ADDRESS',
                    help='run the members on the Dask cluster at ADDRESS (tcp://host:8786), '
                         'or "local" for a LocalCluster on this machine; default: in-process '
                         '(same results either way)')
    mc.set_defaults(func=_cmd_montecarlo)
    rp = sub.add_parser('report', help='reproduce a paper from bags: report.md + figures')
    rp.add_argument('paper', choices=['paper-000', 'paper-001', 'steering'])
    rp.add_argument('--out', required=True, help='report directory (runs are kept inside)')
    rp.add_argument('--duration', type=float, default=None,
                    help='paper-001: simulated seconds (10 .. 100000) instead of the full 60 '
                         'min; shorter than 60 min gives no verdict')
    rp.add_argument('--overwrite', action='store_true',
                    help='replace a report (finished or not) already in --out')
    rp.set_defaults(func=_cmd_report)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``tbm-sim`` console script."""
    try:
        args = build_parser().parse_args(_glue_negative(sys.argv[1:] if argv is None else argv))
    except SystemExit as exc:  # --help (0) or a one-line usage error (2)
        return exc.code if isinstance(exc.code, int) else 2
    interrupts.install()  # Ctrl-C and a polite kill close the bag, never mid-record
    try:
        return int(args.func(args))
    except KeyboardInterrupt:
        print('tbm-sim: interrupted', file=sys.stderr)
        return 130
    except (InputError, bag.BagError) as exc:
        print(f'tbm-sim: error: {exc}', file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader went away (`| head`): stop quietly, as cat does
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    except OSError as exc:
        where = f'{exc.filename}: ' if exc.filename else ''
        print(f'tbm-sim: error: {where}{exc.strerror or exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
