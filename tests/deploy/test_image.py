"""The Dockerfile and .dockerignore, checked statically (no Docker engine here): slim Python
3.11, a non-root user, a health check, `tla` as entry point, and a build context that holds
what the image needs and no credentials."""

import fnmatch
import re

from .spec import DEPLOY, REPO, TLA_IMAGE_SCENARIOS

DOCKERFILE = REPO / "Dockerfile"


def instructions() -> list[tuple[str, str]]:
    text = re.sub(r"\\\n", " ", DOCKERFILE.read_text())
    out = []
    for raw in text.splitlines():
        line = raw.strip()
        if line and not line.startswith("#"):
            word, _, rest = line.partition(" ")
            out.append((word.upper(), rest.strip()))
    return out


def final_stage() -> list[tuple[str, str]]:
    ins = instructions()
    last_from = max(i for i, (w, _) in enumerate(ins) if w == "FROM")
    return ins[last_from:]


def test_base_is_slim_python_311_and_runs_as_a_non_root_user() -> None:
    ins = instructions()
    args = dict(a.split("=", 1) for w, a in ins if w == "ARG" and "=" in a)
    froms = [a.replace("${PYTHON}", args["PYTHON"]) for w, a in ins if w == "FROM"]
    assert all(f.split()[0] == "python:3.11-slim" for f in froms), froms
    users = [a for w, a in final_stage() if w == "USER"]
    assert users and users[-1].split(":")[0] not in {"0", "root"}


def test_entrypoint_health_check_and_default_command() -> None:
    stage = dict(final_stage())
    assert stage["ENTRYPOINT"] == '["tla"]'
    assert stage["CMD"] == '["--help"]'
    assert stage["HEALTHCHECK"].endswith('CMD ["tla", "health"]')
    assert "EXPOSE" in stage and stage["EXPOSE"] == "8000"


def test_build_context_has_what_the_image_copies_and_no_credentials() -> None:
    patterns = [ln.strip() for ln in (REPO / ".dockerignore").read_text().splitlines()]
    patterns = [p for p in patterns if p and not p.startswith("#")]

    def included(path: str) -> bool:
        keep = True
        for p in patterns:
            negate = p.startswith("!")
            pat = p[1:] if negate else p
            pat = pat.rstrip("/")
            if fnmatch.fnmatch(path, pat) or path.startswith(pat + "/"):
                keep = negate
        return keep

    for word, rest in instructions():
        if word == "COPY" and "--from" not in rest:
            for source in rest.split()[:-1]:
                matches = list(REPO.glob(source))
                assert matches, f"COPY {source}: nothing in the repository"
                assert all(included(str(m.relative_to(REPO))) for m in matches), source
    assert not included("deploy/zenoh/credentials.dev.txt")
    assert not included("deploy/zenoh/client-activemap.json5")
    assert included("services/cli/health.py")
    copied = [r for w, r in instructions() if w == "COPY" and TLA_IMAGE_SCENARIOS in r]
    assert copied == [f"scenarios/*.json {TLA_IMAGE_SCENARIOS}/"]
    assert (DEPLOY / "compose.yaml").is_file()
