"""Which workers a local batch cluster starts: CPU workers, or one per CUDA device pinned to it.

This machine has no GPU: these tests check the assignment (each worker's environment, resources,
the variant a worker insists on) with device lists given or faked, not a render on a GPU.
"""
import pytest

from iblkit.batch.cluster import CUDA_VARIANT, cuda_devices, local_workers, parse_gpus
from iblkit.batch.tasks import check_variant
from iblkit.errors import IblkitError


def _smi(*ids):
    return lambda: list(ids)


def test_devices_come_from_cuda_visible_devices_then_nvidia_smi():
    assert cuda_devices({}, _smi("0", "1")) == ["0", "1"]
    assert cuda_devices({}, _smi()) == []
    # the devices this process was given, by index or UUID, up to CUDA's first invalid entry
    assert cuda_devices({"CUDA_VISIBLE_DEVICES": "2,3"}, _smi("0", "1", "2", "3")) == ["2", "3"]
    assert cuda_devices({"CUDA_VISIBLE_DEVICES": "GPU-8f1c,GPU-77aa"}, _smi("0")) == ["GPU-8f1c", "GPU-77aa"]
    assert cuda_devices({"CUDA_VISIBLE_DEVICES": "1,-1,0"}, _smi("0", "1")) == ["1"]
    assert cuda_devices({"CUDA_VISIBLE_DEVICES": ""}, _smi("0")) == []
    assert cuda_devices({"IBLKIT_NO_CUDA": "1"}, _smi("0")) == []


def test_gpus_option():
    assert parse_gpus(None) is None and parse_gpus("auto") is None
    assert parse_gpus("none") == [] and parse_gpus("0, 1") == ["0", "1"] and parse_gpus([3]) == ["3"]
    for bad in ("0,,1", "0,0", "-1", [], 3.5):
        with pytest.raises(IblkitError):
            parse_gpus(bad)


def test_one_worker_per_device_pinned_to_it_on_the_cuda_variant():
    ws = local_workers(None, "auto", {"CUDA_VISIBLE_DEVICES": "1,3"}, _smi())
    assert [w["env"]["CUDA_VISIBLE_DEVICES"] for w in ws] == ["1", "3"]
    assert all(w["env"]["IBLKIT_VARIANT"] == CUDA_VARIANT == "cuda_ad_rgb" for w in ws)
    assert all(w["resources"] == {"GPU": 1} for w in ws) and len({w["name"] for w in ws}) == 2
    assert [w["env"]["CUDA_VISIBLE_DEVICES"] for w in local_workers(None, "auto", {}, _smi("0", "1"))] == ["0", "1"]
    assert [w["env"]["CUDA_VISIBLE_DEVICES"] for w in local_workers(2, "2,0", {}, _smi())] == ["2", "0"]


def test_cpu_workers_without_devices_or_with_gpus_none():
    for ws in (local_workers(None, "auto", {}, _smi()), local_workers(None, "none", {}, _smi("0", "1"))):
        assert len(ws) == 1 and ws[0]["resources"] == {}
        # kept off CUDA, so that CPU workers on a GPU machine do not all pick device 0
        assert ws[0]["env"] == {"IBLKIT_NO_CUDA": "1"}
    assert len(local_workers(3, "none", {}, _smi("0"))) == 3
    with pytest.raises(IblkitError, match="one worker per device"):
        local_workers(3, "auto", {}, _smi("0", "1"))


def test_a_gpu_worker_refuses_another_variant():
    check_variant("cuda_ad_rgb", "cuda_ad_rgb")
    check_variant("llvm_ad_rgb", None)
    with pytest.raises(RuntimeError, match="cuda_ad_rgb.*scalar_rgb"):
        check_variant("scalar_rgb", "cuda_ad_rgb")
