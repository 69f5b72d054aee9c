"""``references build`` and ``references add``."""

from __future__ import annotations

import argparse
from pathlib import Path

from sitl.cli.common import add_quiet, add_set
from sitl.config.defaults import BANK_FAR_M, BANK_NEAR_M, DETECTORS
from sitl.errors import EXIT_OK


def cmd_build(args: argparse.Namespace) -> int:
    from sitl.bridges.references import _check_count_range, build_bank
    from sitl.config.overrides import parse_set
    from sitl.world.setup import prepare

    if args.near is not None and args.far is not None:  # bad numbers fail before the scenario is prepared
        _check_count_range(args.count, args.near, args.far)
    prep = prepare(args.scenario, parse_set(args.set))
    bank, views = build_bank(prep, Path(args.out), args.count, args.detector, args.near, args.far, args.overwrite)
    if not args.quiet:
        n_kp = [len(r.keypoints) for r in bank.references]
        print(f"{args.out}/: {len(bank)} references of {prep.world.runway.airport} {prep.world.runway.designator} "
              f"({prep.scenario.camera.width_px}x{prep.scenario.camera.height_px}, {args.detector}, "
              f"{min(n_kp)}-{max(n_kp)} keypoints, {-views[0].along_m:.0f}-{-views[-1].along_m:.0f} m)")
    return EXIT_OK


def cmd_add(args: argparse.Namespace) -> int:
    import numpy as np

    from sitl.bridges.references import add_video_frame
    from sitl.config.values import parse_floats

    polygon = np.array(parse_floats(args.roi, 8, "--roi"), dtype=np.float64).reshape(4, 2)
    bank, name = add_video_frame(args.video, args.frame, polygon, Path(args.bank), args.detector, args.name, args.mask)
    if not args.quiet:
        print(f"{args.bank}/: added {name} ({len(bank.references[-1].keypoints)} keypoints); {len(bank)} references")
    return EXIT_OK


def cmd_from_video(args: argparse.Namespace) -> int:
    from sitl.bridges.references import bank_from_video, write_cross_match

    bank, names = bank_from_video(args.video, args.corners, Path(args.bank), args.detector, args.contrast, args.mask)
    doc = write_cross_match(bank, Path(args.bank)) if len(bank) >= 2 else None
    if not args.quiet:
        print(f"{args.bank}/: added {len(names)} frames of {args.video}; {len(bank)} references")
        _print_cross_match(doc, args.bank)
    return EXIT_OK


def cmd_check(args: argparse.Namespace) -> int:
    from sitl.bridges.references import write_cross_match
    from sitl.errors import InputError
    from vision.references import BankError, ReferenceBank

    try:
        bank = ReferenceBank.load(args.bank)
    except BankError as exc:
        raise InputError("--bank", args.bank, str(exc)) from None
    if len(bank) < 2:
        raise InputError("--bank", args.bank, f"has {len(bank)} reference; a cross-match needs at least 2")
    doc = write_cross_match(bank, Path(args.bank))
    if not args.quiet:
        _print_cross_match(doc, args.bank)
    return EXIT_OK


def _print_cross_match(doc: dict | None, bank: str) -> None:
    if doc is None:
        print("cross-match: one reference only, nothing to match it against")
        return
    print(f"cross-match: {doc['found']} of {doc['count']} references found by the others (leave-one-out)")
    for r in doc["references"]:
        got = (f"{r['best_reference']}: {r['inliers']} inliers, IoU {r['iou']:.2f}" if r["found_by_others"]
               else "NOT found by the others")
        print(f"  {r['name']:<28} {got}")
    print(f"  ({bank}/cross_match.json, cross_match.html)")


def _add_mask_flag(p: argparse.ArgumentParser) -> None:
    p.add_argument("--mask", default=None, metavar="PNG",
                   help="a new bank's view mask: an image of the frames' size, white where the world is seen, "
                   "black on the airframe (a nose, a boom, a wiper at rest); no feature is matched there, in the "
                   "references or in the live frames")


def register(sub: argparse._SubParsersAction) -> None:
    ref = sub.add_parser("references", help="build or extend the vision pipeline's reference bank",
                         description="Reference banks: images of one runway with its polygon marked, "
                         "features cached (the feature-matching stage of the vision pipeline).")
    rsub = ref.add_subparsers(dest="references_command", metavar="ACTION", required=True,
                              parser_class=sub._parser_class)  # noqa: SLF001 - one error style
    b = rsub.add_parser("build", help="render references along a scenario's approach and save the bank",
                        description="Render COUNT frames of the scenario's runway on its approach (clear "
                        "daylight, the scenario's camera and seed), distances spread from --far to --near, and "
                        "save the bank (manifest.json, features.npz, images/). --set vision.bank_conditions=[clear,"
                        "fog,night] renders each view in each of those weathers; --set vision.contrast=clahe "
                        "normalises contrast before detection (fog, night).")
    b.add_argument("scenario", help="scenario YAML file, or the name of a shipped one")
    b.add_argument("--count", type=int, default=12, metavar="N", help="number of references (default 12)")
    b.add_argument("--out", required=True, metavar="DIR", help="bank folder to write")
    b.add_argument("--detector", default="surf", choices=DETECTORS, help="feature detector (default surf)")
    b.add_argument("--near", type=float, default=None, metavar="M",
                   help=f"nearest distance (m; default the scenario's vision.bank_near_m, {BANK_NEAR_M:.0f})")
    b.add_argument("--far", type=float, default=None, metavar="M",
                   help=f"farthest distance (m; default the scenario's vision.bank_far_m, {BANK_FAR_M:.0f})")
    add_set(b)
    b.add_argument("--overwrite", action="store_true", help="replace a non-empty folder that is not a bank")
    add_quiet(b)
    b.set_defaults(func=cmd_build)
    a = rsub.add_parser("add", help="add a frame of a real video, with its runway polygon, to a bank",
                        description="Add frame N of VIDEO (a video file or image folder) with the runway polygon "
                        "the operator marked (near-left, near-right, far-right, far-left, in pixels) to the bank "
                        "at --bank (created when it does not exist).")
    a.add_argument("video", help="video file or folder of images")
    a.add_argument("--frame", type=int, required=True, metavar="N", help="frame index (0-based)")
    a.add_argument("--roi", required=True, metavar="x1,y1,x2,y2,x3,y3,x4,y4",
                   help="runway corners near-left, near-right, far-right, far-left (px)")
    a.add_argument("--bank", required=True, metavar="DIR", help="bank folder (created if missing)")
    a.add_argument("--detector", default=None, choices=DETECTORS, help="detector of a new bank (default surf)")
    a.add_argument("--name", default=None, help="reference name (default <video>_fNNNNN)")
    _add_mask_flag(a)
    add_quiet(a)
    a.set_defaults(func=cmd_add)
    v = rsub.add_parser("from-video", help="build or extend a bank from a video and a CSV of marked runway corners",
                        description="Add every frame listed in the corners CSV (header frame,x1,y1,x2,y2,x3,y3,x4,y4: "
                        "frame index from 0, then the runway corners near-left, near-right, far-right, far-left in "
                        "pixels; one row a frame, increasing) of VIDEO to the bank at --bank (created when missing), "
                        "then match every reference against the others and write cross_match.json and "
                        "cross_match.html there.")
    v.add_argument("video", help="video file or folder of images")
    v.add_argument("--corners", required=True, metavar="CSV", help="the marked corners (see above)")
    v.add_argument("--bank", required=True, metavar="DIR", help="bank folder (created if missing)")
    v.add_argument("--detector", default=None, choices=DETECTORS, help="detector of a new bank (default surf)")
    v.add_argument("--contrast", default="none", choices=["none", "clahe"],
                   help="contrast normalisation of a new bank (clahe: fog, night); default none")
    _add_mask_flag(v)
    add_quiet(v)
    v.set_defaults(func=cmd_from_video)
    c = rsub.add_parser("check", help="match every reference of a bank against the others (cross-match report)",
                        description="Match each reference against the others as a live frame is matched; print "
                        "per reference what the others find (inliers, IoU with its marked polygon) and write "
                        "cross_match.json and cross_match.html in the bank folder.")
    c.add_argument("--bank", required=True, metavar="DIR", help="bank folder")
    add_quiet(c)
    c.set_defaults(func=cmd_check)
