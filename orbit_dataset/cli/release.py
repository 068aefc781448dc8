"""``orbit release``: inspect and validate a release (``info``), author one (``author``), or
publish one to the Hugging Face Hub (``publish``)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from pathlib import Path

from orbit_dataset.cli import options
from orbit_dataset.errors import InvalidInputError

HELP = "summarise and validate a release, author one, or publish one to the Hub"

DESCRIPTION = """\
A release is the metadata the package distributes instead of videos: sources
(URL, licence, fingerprints), clips (source times, ground-truth world_from_rig,
rotation seed and spec, tags, per-frame fingerprints). See docs/release-format.md.

  info    print a summary (clips per tag, mode, noise, format; frames) after
          validating every rule and re-synthesizing every clip's trajectory
  author  render and fingerprint a release from a recipe: a built-in one ("mini",
          "controls", "wild"),
          a JSON recipe, or an existing release re-seeded (--from)
  publish upload a release folder (metadata only: never videos or renders) and a
          dataset card to a Hugging Face Hub dataset repo; prints the pinned
          hf://USER/NAME@<commit> that `orbit build` takes
"""

EXAMPLES = """\
examples:
  orbit release info mini
  orbit release info path/to/release --json
  orbit release author --recipe mini --out my-mini
  orbit release author --recipe recipe.json --out orbit-v2 --source-dir videos/
  orbit release author --from mini --master-seed 7 --hfov-range 60 90 --out mini-seed7
  orbit release author --recipe annotated/recipe.json --out my-street --accept-unscaled
  orbit release publish my-mini --repo alice/orbit-my-mini
  orbit build hf://alice/orbit-my-mini@<commit printed by publish> --out orbit
"""

#: Recipes built into the package (orbit_builder.<name>.mini_recipe).
BUILTIN_RECIPES = ("mini", "controls", "wild")


def register(subparsers) -> None:
    p = subparsers.add_parser("release", help=HELP, description=DESCRIPTION, epilog=EXAMPLES,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    actions = p.add_subparsers(dest="release_command", metavar="ACTION", required=True)

    info = actions.add_parser("info", help="summarise and validate a release",
                              description="Validate a release (every rule, and every clip's trajectory hash) and "
                                          "print its summary.")
    info.add_argument("release", help='embedded release name ("mini") or a release folder')
    info.add_argument("--json", action="store_true", help="print the summary as JSON instead of Markdown")
    info.add_argument("--no-verify", action="store_true",
                      help="skip re-synthesizing the trajectories (the format rules still run)")
    info.set_defaults(func=run_info)

    au = actions.add_parser("author", help="author a release (render once, fingerprint, validate, write)",
                            description="Author a release: draw rotation seeds from a master seed, sample every "
                                        "clip's spec, render each clip once to fingerprint its frames, validate, "
                                        "and write the release folder.",
                            epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    src = au.add_mutually_exclusive_group(required=True)
    src.add_argument("--recipe", help=f"built-in recipe ({', '.join(BUILTIN_RECIPES)}) or a JSON recipe file")
    src.add_argument("--from", dest="from_release", metavar="RELEASE",
                     help="derive a variant of this release (same sources, GT and clips; new seeds)")
    au.add_argument("--out", required=True, help="output release folder")
    au.add_argument("--overwrite", action="store_true", help="replace an existing release folder")
    au.add_argument("--master-seed", type=int, default=None,
                    help="master seed of the rotation seeds (default: the recipe's; required with --from)")
    au.add_argument("--name", default=None, help="release name (default: the recipe's, or <name>-seed<N>)")
    au.add_argument("--version", default=None, help="release version (default: the recipe's / the source's)")
    au.add_argument("--hfov-range", nargs=2, type=options.degrees, metavar=("LOW", "HIGH"), default=None,
                    help="draw HFOVs uniformly from [LOW, HIGH] degrees instead of [30, 120]")
    for comp, choices in (("mode", "original, cinematic, scan, waypoints, roll, orbit"),
                          ("noise", "none, medium, large"),
                          ("format", "16:9-landscape, 16:9-portrait, 4:3-landscape, 4:3-portrait")):
        au.add_argument(f"--force-{comp}", default=None, help=f"with --from: give every clip this {comp} ({choices})")
    au.add_argument("--cache", default=None, help="source cache folder (synthetic sources are rendered there; "
                                                  "default: $XDG_CACHE_HOME or ~/.cache, /orbit-dataset/sources)")
    au.add_argument("--source-dir", default=None, help="folder of downloaded sources named <source id>.mp4")
    au.add_argument("--frames", type=int, default=None,
                    help="(mini) frames per source, clips scaled alike (default 300; smaller for a quick try)")
    au.add_argument("--height", type=int, default=None, help="(mini) source height in pixels (default 512)")
    au.add_argument("--accept-unscaled", action="store_true",
                    help='author a recipe whose sources include scale_method "none" (ground truth at SfM scale, '
                         "not metres); the release records it")
    au.add_argument("--no-progress", action="store_true", help="no progress (bars on a terminal, plain lines on stderr otherwise)")
    au.set_defaults(func=run_author)

    pub = actions.add_parser("publish", help="upload a release's metadata and a card to a Hub dataset repo",
                             description="Validate a release folder and upload its four files (release.json, "
                                         "sources.parquet, clips.parquet, SUMMARY.md) and a dataset card (README.md) "
                                         "in one commit to a Hugging Face Hub dataset repo (created if missing). "
                                         "A folder holding anything else (videos, renders) is refused: only metadata "
                                         "is published. Prints hf://USER/NAME@<commit> for `orbit build`.",
                             epilog="examples:\n  orbit release publish my-mini --repo alice/orbit-my-mini\n"
                                    "  orbit release publish my-mini --repo my-org/orbit --private --branch v2\n"
                                    "  HF_TOKEN=hf_... orbit release publish my-mini --repo alice/orbit-my-mini\n\n"
                                    "token: --token, else HF_TOKEN, else the login of `hf auth login`",
                             formatter_class=argparse.RawDescriptionHelpFormatter)
    pub.add_argument("release", help="release folder (as `orbit release author --out` wrote it)")
    pub.add_argument("--repo", required=True, metavar="USER/NAME", help="Hub dataset repo id (created if missing)")
    pub.add_argument("--private", action="store_true", help="create the repo private (an existing repo keeps its "
                                                            "visibility)")
    pub.add_argument("--branch", default="main", help="branch to commit to (default main; created if missing)")
    pub.add_argument("--endpoint", default=None, help="Hub URL (default: $HF_ENDPOINT or https://huggingface.co)")
    pub.add_argument("--token", default=None, help="Hub token with write access (default: $HF_TOKEN or the "
                                                   "`hf auth login` token; prefer those to a token on the command line)")
    pub.add_argument("--message", default=None, help="commit message (default: Publish ORBIT release NAME VERSION)")
    pub.set_defaults(func=run_publish)


def run_info(args) -> int:
    from orbit_dataset.release.io import format_summary, load_release, release_summary

    release = load_release(args.release, verify_trajectories=not args.no_verify)
    checked = "every rule" + ("" if args.no_verify else " and every trajectory hash")
    if args.json:
        out = release_summary(release)
        out["valid"] = True
        out["trajectories_verified"] = not args.no_verify
        out["content_fingerprint"] = release.fingerprint()
        print(json.dumps(out, indent=2))
    else:
        sys.stdout.write(format_summary(release))
        print(f"\nvalid: {checked} passed ({len(release.sources)} sources, {len(release.clips)} clips, "
              f"{release.n_frames} frames)")
    return 0


def _default_cache():
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "orbit-dataset" / "sources"


def run_author(args) -> int:
    from orbit_builder.authoring.author import derive_release
    from orbit_builder.authoring.mini import HEIGHT, SOURCE_FRAMES, mini_recipe
    from orbit_builder.authoring.recipe import load_recipe
    from orbit_builder.progress import stage_bars
    from orbit_dataset.release.io import load_release

    # bars on a terminal, plain lines on stderr otherwise (as orbit build)
    progress = None if args.no_progress else stage_bars("orbit release author")
    common = {"out": Path(args.out), "overwrite": args.overwrite,
              "cache_dir": Path(args.cache) if args.cache else _default_cache(),
              "local_dir": Path(args.source_dir) if args.source_dir else None, "progress": progress}
    forced = {k: v for k, v in (("mode", args.force_mode), ("noise", args.force_noise),
                                ("frame_format", args.force_format)) if v is not None}
    hfov = tuple(args.hfov_range) if args.hfov_range else None
    if args.from_release:
        if args.master_seed is None:
            raise InvalidInputError("--from needs --master-seed (the variant's new master seed)")
        if args.accept_unscaled:
            raise InvalidInputError("--accept-unscaled goes with --recipe (a variant keeps its release's ground truth)")
        base = load_release(args.from_release)
        release = derive_release(base, master_seed=args.master_seed, name=args.name, version=args.version,
                                 hfov_range=hfov, force=forced or None, **common)
    else:
        if forced:
            raise InvalidInputError("--force-mode/--force-noise/--force-format go with --from; a recipe forces "
                                    "components per clip")
        if args.recipe == "wild":
            from orbit_builder.authoring.wild import wild_recipe

            if args.frames or args.height:
                raise InvalidInputError("--frames/--height shrink the synthetic recipes (mini, controls), not wild")
            recipe = wild_recipe()
        elif args.recipe in BUILTIN_RECIPES:
            from orbit_builder.authoring.controls import controls_recipe

            make = controls_recipe if args.recipe == "controls" else mini_recipe
            recipe = make(args.frames or SOURCE_FRAMES, args.height or HEIGHT)
        else:
            if args.frames or args.height:
                raise InvalidInputError("--frames/--height only shrink the built-in recipes")

            recipe = load_recipe(args.recipe)

        changes = {k: v for k, v in (("master_seed", args.master_seed), ("name", args.name),
                                     ("version", args.version), ("hfov_range", hfov)) if v is not None}
        recipe = dataclasses.replace(recipe, **changes)
        release = recipe.author(accept_unscaled=args.accept_unscaled, **common)
    print(f"wrote release {release.name!r} {release.version} to {args.out}: {len(release.sources)} sources, "
          f"{len(release.clips)} clips, {release.n_frames} frames; content fingerprint {release.fingerprint()[:16]}")
    return 0


def run_publish(args) -> int:
    from orbit_builder.authoring.publish import publish_release

    done = publish_release(args.release, args.repo, private=args.private, branch=args.branch,
                           endpoint=args.endpoint, token=args.token, commit_message=args.message)
    print(f"published {args.release} to {done.endpoint}/datasets/{done.repo_id} (branch {done.branch}, commit "
          f"{done.commit_sha}; content fingerprint {done.content_fingerprint[:16]})")
    print("build it with:")
    print(f"  orbit build {done.pinned_url}")
    return 0
