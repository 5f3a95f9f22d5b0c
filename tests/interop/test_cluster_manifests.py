"""The cluster files of deploy/study/ checked by tools nobody here wrote: the Kubernetes Indexed
Job and its merge Job against the Kubernetes API schema (kubernetes-validate, strict: unknown
fields refused), the image's Containerfile by hadolint; and the entry point's mapping from the
engine's variables to `rig study --shard`, run as a pod or an array task runs it. (The Slurm
array job itself runs on a real slurmctld in tests/slurm/run.sh.)"""

import os
import pathlib
import re
import subprocess
import sys

import kubernetes_validate
import pytest
import yaml

ROOT = pathlib.Path(__file__).resolve().parents[2]
STUDY = ROOT / "deploy" / "study"
BIN = pathlib.Path(sys.executable).parent


def manifests():
    return [STUDY / "kubernetes.yaml", STUDY / "kubernetes-merge.yaml"]


@pytest.mark.parametrize("version", [None, "1.33.0"])
@pytest.mark.parametrize("path", manifests(), ids=lambda p: p.name)
def test_manifests_follow_the_kubernetes_schema(path, version):
    # None: the newest release the pinned validator knows.
    version = version or kubernetes_validate.latest_version()
    for doc in yaml.safe_load_all(path.read_text()):
        kubernetes_validate.validate(doc, version, strict=True)


def test_the_validator_refuses_what_kubernetes_would():
    doc = yaml.safe_load((STUDY / "kubernetes.yaml").read_text())
    doc["spec"]["completionMod"] = doc["spec"].pop("completionMode")
    with pytest.raises(kubernetes_validate.ValidationError):
        kubernetes_validate.validate(doc, kubernetes_validate.latest_version(), strict=True)


def test_the_indexed_job_passes_its_completions_as_the_shard_count():
    job = yaml.safe_load((STUDY / "kubernetes.yaml").read_text())
    spec = job["spec"]
    assert spec["completionMode"] == "Indexed"
    env = {e["name"]: e["value"] for e in spec["template"]["spec"]["containers"][0]["env"]}
    assert int(env["SHARDS"]) == spec["completions"], "SHARDS must equal completions"
    for path in manifests():
        for doc in yaml.safe_load_all(path.read_text()):
            for c in doc["spec"]["template"]["spec"]["containers"]:
                assert not c["image"].endswith(":latest") and ":" in c["image"], c["image"]


def test_the_containerfile_lints_and_pins_its_bases():
    path = STUDY / "Containerfile"
    out = subprocess.run([str(BIN / "hadolint"), "--failure-threshold", "info", str(path)], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
    bases = re.findall(r"^FROM\s+(\S+)", path.read_text(), re.M)
    assert bases, "no FROM"
    for base in bases:
        # A release tag (digits in it), never latest or a bare name.
        name, _, tag = base.rpartition(":")
        assert name and tag != "latest" and re.search(r"\d", tag), base
    # The paths the manifests run exist in the image.
    text = path.read_text()
    assert "COPY deploy/study /opt/railrig/deploy/study" in text
    assert 'ENTRYPOINT ["/opt/railrig/deploy/study/shard.sh"]' in text


def entry_point(env, tmp_path):
    """deploy/study/shard.sh with RIG a stand-in that prints its arguments."""
    fake = tmp_path / "rig"
    fake.write_text('#!/bin/sh\necho "$@"\n')
    fake.chmod(0o755)
    clean = {k: v for k, v in os.environ.items() if not k.startswith(("SLURM_", "JOB_COMPLETION", "SHARDS"))}
    return subprocess.run(
        [str(STUDY / "shard.sh"), "/spec/study.toml", "/results"],
        env={**clean, "RIG": str(fake), "JOBS": "2", **env},
        capture_output=True,
        text=True,
    )


def test_a_pod_runs_the_shard_of_its_completion_index(tmp_path):
    out = entry_point({"JOB_COMPLETION_INDEX": "3", "SHARDS": "10"}, tmp_path)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["study", "/spec/study.toml", "--out", "/results/shard-3", "--shard", "3/10", "--jobs", "2"]


def test_an_array_task_resubmitted_alone_is_refused_without_the_shard_count(tmp_path):
    # `sbatch --array=3` after a cancel: Slurm says the array has one task.
    out = entry_point({"SLURM_ARRAY_TASK_ID": "3", "SLURM_ARRAY_TASK_COUNT": "1"}, tmp_path)
    assert out.returncode == 2
    assert "SHARDS=N" in out.stderr, out.stderr
    out = entry_point({"SLURM_ARRAY_TASK_ID": "3", "SLURM_ARRAY_TASK_COUNT": "1", "SHARDS": "10"}, tmp_path)
    assert out.returncode == 0, out.stderr
    assert "--shard 3/10" in out.stdout


def test_no_index_is_refused(tmp_path):
    out = entry_point({"SHARDS": "10"}, tmp_path)
    assert out.returncode == 2 and "no shard index" in out.stderr
