#!/usr/bin/env python3
"""Submit an "Ingress Design Sweep" job to a Flamenco Manager through its API: no Blender, no .blend.

Blender's Flamenco add-on submits only from a saved .blend, which it packs with BAT; this job uses
no blend file, so this script is the direct way (standard library only, Python 3.9+):

    python farm/flamenco/submit.py --manager http://manager:8080 --name "roof sweep" \\
        --set addon_root=/shared/ingress_addon --set out_dir=/shared/sweeps/roof \\
        --set grid="d=0.78:1.10:9 s=-0.06:0.09:6" --set strategies=A_head_first,B_hips_first
    python farm/flamenco/submit.py ... --settings sweep.json     # settings from a JSON object
    python farm/flamenco/submit.py ... --check                   # compile on the Manager, queue nothing

Before submitting it checks what can be checked from outside: the Manager's version (the job type
needs Flamenco 3.3+ for the Worker command `exec`), that the job type is installed, and that every
setting is one of the job type's (a typo would otherwise be ignored); it warns about Workers older
than 3.3.  Values given with --set are converted to the setting's declared type.  The Manager
compiles the job with the job type's own checks and their message is printed on refusal.
Exit status: 0 submitted (or checked), 2 refused, with a one-line message.
"""

from __future__ import annotations

import argparse
import json
import sys
import urllib.error
import urllib.request

JOB_TYPE = "ingress-sweep"
MIN_VERSION = (3, 3)


class SubmitError(Exception):
    """A refusal, with the one-line message the user sees."""


def parse_version(text: str) -> tuple[int, int]:
    """'3.5', '3.3.1', '3.9-alpha0 (v3.8-12-g...)' -> (major, minor)."""
    head = text.strip().split()[0].split("-")[0] if text.strip() else ""
    parts = head.split(".")
    try:
        return int(parts[0]), int(parts[1])
    except (IndexError, ValueError):
        raise SubmitError(f"cannot read the Flamenco version {text!r}") from None


def _request(manager: str, method: str, path: str, body: dict | None = None) -> tuple[int, object]:
    url = manager.rstrip("/") + path
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(url, data=data, method=method, headers={"Content-Type": "application/json",
                                                                         "Accept": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=30) as res:
            payload = res.read()
            return res.status, (json.loads(payload) if payload else None)
    except urllib.error.HTTPError as err:
        payload = err.read()
        try:
            return err.code, json.loads(payload)
        except ValueError:
            return err.code, {"message": payload.decode(errors="replace").strip()}
    except (urllib.error.URLError, OSError) as err:
        reason = getattr(err, "reason", err)
        raise SubmitError(f"cannot reach the Flamenco Manager at {url}: {reason}") from None


_ARTICLE = {"int32": "an int32", "float": "a float"}


def _typed(spec: dict, text: str):
    kind = spec.get("type")
    try:
        if kind == "int32":
            return int(text)
        if kind == "float":
            return float(text)
    except ValueError:
        raise SubmitError(f"setting '{spec['key']}': {text!r} is not {_ARTICLE[kind]}") from None
    if kind == "bool":
        if text.lower() not in ("true", "false", "1", "0", "yes", "no"):
            raise SubmitError(f"setting '{spec['key']}': {text!r} is not a bool")
        return text.lower() in ("true", "1", "yes")
    return text


def build_settings(job_type: dict, settings_file: str | None, pairs: list[str]) -> dict:
    """The settings from a JSON file and KEY=VALUE pairs, each a setting of the job type."""
    specs = {s["key"]: s for s in job_type.get("settings", [])}
    settings: dict = {}
    if settings_file:
        try:
            with open(settings_file, encoding="utf-8") as f:
                settings = json.load(f)
        except (OSError, ValueError) as err:
            raise SubmitError(f"{settings_file}: {err}") from None
        if not isinstance(settings, dict):
            raise SubmitError(f"{settings_file}: expected a JSON object of settings")
    for pair in pairs:
        key, eq, value = pair.partition("=")
        if not eq:
            raise SubmitError(f"--set {pair!r}: expected KEY=VALUE")
        if key not in specs:
            raise SubmitError(f"--set {key}: the job type has no such setting ({', '.join(specs)})")
        settings[key] = _typed(specs[key], value)
    unknown = sorted(set(settings) - set(specs))
    if unknown:
        raise SubmitError(f"{settings_file}: the job type has no setting {', '.join(unknown)}")
    return settings


def submit(manager: str, name: str, settings_file: str | None, pairs: list[str], *, check: bool = False,
           priority: int = 50, platform: str | None = None, warn=print) -> dict:
    """Check the Manager and submit (or only compile, with check=True); returns the Manager's answer."""
    status, version = _request(manager, "GET", "/api/v3/version")
    if status != 200 or not isinstance(version, dict) or "shortversion" not in version:
        raise SubmitError(f"{manager} does not answer as a Flamenco Manager (GET /api/v3/version: {status})")
    if parse_version(version["shortversion"]) < MIN_VERSION:
        raise SubmitError(f"Flamenco Manager {version['shortversion']} at {manager}: the {JOB_TYPE} job type "
                          f"needs Flamenco {MIN_VERSION[0]}.{MIN_VERSION[1]} or newer (Worker command exec)")
    status, job_type = _request(manager, "GET", f"/api/v3/jobs/type/{JOB_TYPE}")
    if status != 200 or not isinstance(job_type, dict):
        raise SubmitError(f"the Manager at {manager} has no job type {JOB_TYPE}: copy "
                          "farm/flamenco/ingress-sweep.js into the scripts/ folder next to flamenco-manager")
    settings = build_settings(job_type, settings_file, pairs)
    status, workers = _request(manager, "GET", "/api/v3/worker-mgt/workers")
    if status == 200 and isinstance(workers, dict):
        for w in workers.get("workers", []):
            try:
                old = parse_version(str(w.get("version", ""))) < MIN_VERSION
            except SubmitError:
                old = True
            if old:
                warn(f"warning: Worker {w.get('name')!r} runs Flamenco {w.get('version')!r}; its tasks of "
                     f"this job fail (needs {MIN_VERSION[0]}.{MIN_VERSION[1]}+)")
    job = {"name": name, "type": JOB_TYPE, "priority": priority, "settings": settings, "metadata": {},
           "submitter_platform": platform or {"win32": "windows"}.get(sys.platform, sys.platform)}
    if job_type.get("etag"):
        job["type_etag"] = job_type["etag"]
    status, answer = _request(manager, "POST", "/api/v3/jobs/check" if check else "/api/v3/jobs", job)
    if status not in (200, 204):
        message = answer.get("message") if isinstance(answer, dict) else answer
        raise SubmitError(f"the Manager refused the job ({status}): {message}")
    return answer if isinstance(answer, dict) else {}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="submit.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--manager", required=True, help="Flamenco Manager URL, e.g. http://manager:8080")
    parser.add_argument("--name", required=True, help="job name")
    parser.add_argument("--settings", metavar="FILE.json", help="job settings as a JSON object")
    parser.add_argument("--set", dest="pairs", action="append", default=[], metavar="KEY=VALUE",
                        help="one job setting (repeatable; wins over --settings)")
    parser.add_argument("--priority", type=int, default=50)
    parser.add_argument("--check", action="store_true", help="let the Manager compile the job, queue nothing")
    args = parser.parse_args(argv)
    try:
        answer = submit(args.manager, args.name, args.settings, args.pairs, check=args.check,
                        priority=args.priority, warn=lambda m: print(m, file=sys.stderr))
    except SubmitError as err:
        print(f"submit.py: {err}", file=sys.stderr)
        return 2
    if args.check:
        print(f"job '{args.name}' compiles on {args.manager}")
    else:
        print(f"submitted job '{args.name}': {answer.get('id', '?')} ({answer.get('status', '?')})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
