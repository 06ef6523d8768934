"""``grasp doctor``: which Vulkan device SAPIEN renders on, through which ICD -- or why none does.

1. Loads the Vulkan loader (``libvulkan.so.1``) and lists the ICD manifests it will read.
2. Asks Vulkan itself (ctypes) for every physical device: name, type, driver name and version, and
   whether it has ``descriptorBindingPartiallyBound`` (SAPIEN 3 needs it; Mesa 22's lavapipe lacks it).
3. Renders one tiny depth frame with SAPIEN in a child process (a crash there cannot take the
   doctor down) and reports the device SAPIEN picked and the frame time.

Exit 0 when a frame rendered, else 1 with the reason and the fix.
"""

from __future__ import annotations

import argparse
import ctypes
import glob
import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import zgrasp

ICD_DIRS = ("/etc/vulkan/icd.d", "/usr/share/vulkan/icd.d", "/usr/local/share/vulkan/icd.d")
DEVICE_TYPES = {0: "other", 1: "integrated GPU", 2: "discrete GPU", 3: "virtual GPU", 4: "CPU"}
FIX = "run `make setup` (it installs Mesa 25's lavapipe from bookworm-backports)"

# Vulkan structure types used below
VK_STRUCTURE_TYPE_APPLICATION_INFO = 0
VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO = 1
VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2 = 1000059000
VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2 = 1000059001
VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_DESCRIPTOR_INDEXING_FEATURES = 1000161001
VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_DRIVER_PROPERTIES = 1000196000
VK_API_VERSION_1_2 = (1 << 22) | (2 << 12)


class _AppInfo(ctypes.Structure):
    _fields_ = [("sType", ctypes.c_int), ("pNext", ctypes.c_void_p), ("pApplicationName", ctypes.c_char_p),
                ("applicationVersion", ctypes.c_uint32), ("pEngineName", ctypes.c_char_p),
                ("engineVersion", ctypes.c_uint32), ("apiVersion", ctypes.c_uint32)]


class _InstanceInfo(ctypes.Structure):
    _fields_ = [("sType", ctypes.c_int), ("pNext", ctypes.c_void_p), ("flags", ctypes.c_uint32),
                ("pApplicationInfo", ctypes.POINTER(_AppInfo)), ("enabledLayerCount", ctypes.c_uint32),
                ("ppEnabledLayerNames", ctypes.c_void_p), ("enabledExtensionCount", ctypes.c_uint32),
                ("ppEnabledExtensionNames", ctypes.c_void_p)]


class _DescriptorIndexing(ctypes.Structure):
    _fields_ = [("sType", ctypes.c_int), ("pNext", ctypes.c_void_p)] + [(f"f{i}", ctypes.c_uint32) for i in range(20)]
    PARTIALLY_BOUND = 17  # descriptorBindingPartiallyBound is the 18th VkBool32


class _Features2(ctypes.Structure):
    _fields_ = [("sType", ctypes.c_int), ("pNext", ctypes.c_void_p), ("features", ctypes.c_uint32 * 55)]


class _DriverProps(ctypes.Structure):
    _fields_ = [("sType", ctypes.c_int), ("pNext", ctypes.c_void_p), ("driverID", ctypes.c_int),
                ("driverName", ctypes.c_char * 256), ("driverInfo", ctypes.c_char * 256),
                ("conformanceVersion", ctypes.c_uint8 * 4)]


class _Props2(ctypes.Structure):
    # VkPhysicalDeviceProperties is 824 bytes on x86-64; a generous buffer holds it.
    _fields_ = [("sType", ctypes.c_int), ("pNext", ctypes.c_void_p), ("props", ctypes.c_uint8 * 1024)]


@dataclass
class VkDevice:
    name: str
    kind: str
    api: str
    driver: str
    driver_info: str
    partially_bound: bool


def _version(v: int) -> str:
    return f"{v >> 22}.{(v >> 12) & 0x3FF}.{v & 0xFFF}"


def icd_files() -> tuple[list[str], str]:
    """The ICD manifests the loader will read, and where that list came from."""
    for env in ("VK_DRIVER_FILES", "VK_ICD_FILENAMES"):
        if os.environ.get(env):
            return [p for p in os.environ[env].split(os.pathsep) if p], f"${env}"
    files = []
    for d in ICD_DIRS:
        files += sorted(glob.glob(os.path.join(d, "*.json")))
    return files, "system ICD directories"


ICD_HINTS = {"llvmpipe": "lvp", "nvidia": "nvidia", "radv": "radeon", "amd": "radeon", "intel": "intel",
             "virtio": "virtio", "venus": "virtio"}


def icd_for(device_name: str, files: list[str]) -> str:
    """The ICD manifest that most likely drives ``device_name`` (by its driver's library name)."""
    name = device_name.lower()
    for hint, lib in ICD_HINTS.items():
        if hint in name:
            for f in files:
                if lib in os.path.basename(f).lower():
                    return f
    return ""


def probe_vulkan() -> tuple[list[VkDevice] | None, str]:
    """Physical devices as Vulkan reports them, or None and why not."""
    try:
        vk = ctypes.CDLL("libvulkan.so.1")
    except OSError as e:
        return None, f"no Vulkan loader (libvulkan.so.1): {e}"
    app = _AppInfo(VK_STRUCTURE_TYPE_APPLICATION_INFO, None, b"grasp-doctor", 1, b"zgrasp", 1, VK_API_VERSION_1_2)
    info = _InstanceInfo(VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO, None, 0, ctypes.pointer(app), 0, None, 0, None)
    instance = ctypes.c_void_p()
    vk.vkCreateInstance.restype = ctypes.c_int
    rc = vk.vkCreateInstance(ctypes.byref(info), None, ctypes.byref(instance))
    if rc != 0:
        what = {-9: "VK_ERROR_INCOMPATIBLE_DRIVER", -3: "VK_ERROR_INITIALIZATION_FAILED"}.get(rc, f"VkResult {rc}")
        return None, f"vkCreateInstance failed ({what}): the loader found no usable driver (ICD)"
    try:
        count = ctypes.c_uint32(0)
        vk.vkEnumeratePhysicalDevices(instance, ctypes.byref(count), None)
        handles = (ctypes.c_void_p * max(count.value, 1))()
        vk.vkEnumeratePhysicalDevices(instance, ctypes.byref(count), handles)
        devices = []
        for i in range(count.value):
            drv = _DriverProps(VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_DRIVER_PROPERTIES, None)
            props = _Props2(VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2, ctypes.cast(ctypes.pointer(drv), ctypes.c_void_p))
            vk.vkGetPhysicalDeviceProperties2(ctypes.c_void_p(handles[i]), ctypes.byref(props))
            raw = bytes(props.props)
            api, _drv_version, _vendor, _device, dtype = (int.from_bytes(raw[k:k + 4], "little") for k in range(0, 20, 4))
            name = raw[20:276].split(b"\0", 1)[0].decode(errors="replace")
            idx = _DescriptorIndexing(VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_DESCRIPTOR_INDEXING_FEATURES, None)
            feats = _Features2(VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2, ctypes.cast(ctypes.pointer(idx), ctypes.c_void_p))
            vk.vkGetPhysicalDeviceFeatures2(ctypes.c_void_p(handles[i]), ctypes.byref(feats))
            devices.append(VkDevice(name, DEVICE_TYPES.get(dtype, str(dtype)), _version(api),
                                    drv.driverName.decode(errors="replace"), drv.driverInfo.decode(errors="replace"),
                                    bool(getattr(idx, f"f{_DescriptorIndexing.PARTIALLY_BOUND}"))))
        return devices, ""
    finally:
        vk.vkDestroyInstance(instance, None)


_RENDER_PROBE = r"""
import json, sys, time
from zgrasp.services.sim.render_env import prepare_environment
prepare_environment()
import numpy as np, sapien
out = {"summary": sapien.render.get_device_summary()}
sapien.render.set_camera_shader_dir("minimal")
t0 = time.perf_counter()
scene = sapien.Scene()
b = scene.create_actor_builder(); b.add_box_visual(half_size=[0.1, 0.1, 0.1]); a = b.build_static(name="box")
a.set_pose(sapien.Pose([1.0, 0, 0]))
e = sapien.Entity(); cam = sapien.render.RenderCameraComponent(64, 48); cam.set_fovx(1.0); cam.near = 0.1; cam.far = 5.0
e.add_component(cam); scene.add_entity(e)
scene.update_render(); cam.take_picture(); d = cam.get_picture("GbufferDepth")
out["first_frame_s"] = time.perf_counter() - t0
dev = scene.render_system.device
out["device"] = f"{dev.name} ({dev.pci_string or 'no PCI id'})"
t0 = time.perf_counter(); scene.update_render(); cam.take_picture(); cam.get_picture("GbufferDepth")
out["frame_s"] = time.perf_counter() - t0
z = 0.1 * 5.0 / (5.0 - float(d[24, 32]) * 4.9)
out["center_depth_m"] = z
print("DOCTOR-JSON " + json.dumps(out))
"""


def render_probe(timeout_s: float = 120.0) -> tuple[dict | None, str]:
    env = dict(os.environ)
    env.setdefault("PYTHONPATH", str(Path(zgrasp.__file__).resolve().parents[1]))
    try:
        r = subprocess.run([sys.executable, "-c", _RENDER_PROBE], capture_output=True, text=True, timeout=timeout_s, env=env)
    except subprocess.TimeoutExpired:
        return None, f"SAPIEN's test render did not finish in {timeout_s:.0f} s"
    for line in r.stdout.splitlines():
        if line.startswith("DOCTOR-JSON "):
            return json.loads(line[len("DOCTOR-JSON "):]), ""
    tail = (r.stderr or r.stdout).strip().splitlines()[-3:]
    return None, f"SAPIEN could not render (exit {r.returncode}): " + " | ".join(tail)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="grasp doctor", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.parse_args(argv)
    from zgrasp.services.sim.render_env import prepare_environment

    prepare_environment()
    ok = True
    files, source = icd_files()
    print(f"Vulkan ICD manifests ({source}):")
    for f in files or ["(none)"]:
        lib = ""
        try:
            with open(f) as fh:
                lib = json.load(fh).get("ICD", {}).get("library_path", "")
        except (OSError, ValueError):
            pass
        print(f"  {f}" + (f" -> {lib}" if lib else ""))
    devices, why = probe_vulkan()
    if devices is None:
        print(f"Vulkan: {why}")
        print(f"fix: {FIX}")
        return 1
    print("Vulkan devices:")
    for d in devices:
        flag = "yes" if d.partially_bound else "NO"
        print(f"  {d.name} [{d.kind}] Vulkan {d.api}, driver {d.driver} {d.driver_info}; descriptorBindingPartiallyBound: {flag}")
    if not devices:
        print("no Vulkan device at all: the ICDs above found no hardware and no CPU driver")
        print(f"fix: {FIX}")
        return 1
    usable = [d for d in devices if d.partially_bound]
    if not usable:
        print("no device has descriptorBindingPartiallyBound, which SAPIEN 3 needs (Mesa before 23 lacks it in lavapipe)")
        print(f"fix: {FIX}")
        ok = False
    result, why = render_probe()
    if result is None:
        print(why)
        print(f"fix: {FIX}")
        return 1
    print(f"SAPIEN renders on: {result['device']}")
    icd = icd_for(result["device"], files)
    if icd:
        print(f"ICD in use: {icd}")
    print(f"SAPIEN device summary: {' '.join(result['summary'].split())}")
    print(f"test frame 64x48: first {result['first_frame_s'] * 1000:.0f} ms (pipeline build), then "
          f"{result['frame_s'] * 1000:.1f} ms; box face at {result['center_depth_m']:.3f} m (expected 0.900)")
    print(f"Mesa shader cache: {os.environ.get('MESA_SHADER_CACHE_DIR', '(Mesa default)')}")
    good = abs(result["center_depth_m"] - 0.9) < 0.01
    if not good:
        print("the test frame rendered but its depth is wrong")
    return 0 if (ok and good) else 1


if __name__ == "__main__":
    sys.exit(main())
