#!/usr/bin/python3
"""PyTorch reference for dvs: the same networks, the fixtures the C++ tests compare to, and weight
conversion between PyTorch state_dicts and dvs checkpoints.

Subcommands: fixtures, to-dvs, from-dvs, check-forward, time, selftest (see tools/README.md).
Runs with Debian's python3-torch (1.13) and python3-numpy; the safetensors format is read and
written here directly, since Debian packages no safetensors module.
"""

import argparse
import contextlib
import copy
import hashlib
import io
import json
import math
import os
import struct
import subprocess
import sys
import tempfile
import time

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

DVS_VERSION = "0.1.0"
CHECKPOINT_FORMAT = "dvs-checkpoint"
FIXTURE_VERSION = "1"


class DvsError(Exception):
    """A file or argument problem, reported as one line without a traceback."""


# ----------------------------------------------------------------------------------------------
# safetensors
# ----------------------------------------------------------------------------------------------

DTYPES = {"F32": np.dtype("<f4"), "I32": np.dtype("<i4"), "I64": np.dtype("<i8"), "U8": np.dtype("u1")}


def _dtype_name(arr):
    for name, dt in DTYPES.items():
        if arr.dtype == dt or arr.dtype == dt.newbyteorder("="):
            return name
    raise DvsError(f"safetensors: unsupported dtype {arr.dtype}")


def write_safetensors(path, tensors, metadata):
    """Writes tensors (name -> numpy array) in sorted-name order with string metadata."""
    header = {}
    blobs = []
    offset = 0
    for name in sorted(tensors):
        arr = np.asarray(tensors[name])
        dtype = _dtype_name(arr)
        raw = np.ascontiguousarray(arr, dtype=DTYPES[dtype]).tobytes()
        header[name] = {"dtype": dtype, "shape": list(arr.shape), "data_offsets": [offset, offset + len(raw)]}
        blobs.append(raw)
        offset += len(raw)
    for key, value in metadata.items():
        if not isinstance(key, str) or not isinstance(value, str):
            raise DvsError(f"safetensors: metadata {key!r} must map a string to a string")
    header["__metadata__"] = dict(sorted(metadata.items()))
    text = json.dumps(header, separators=(",", ":")).encode("utf-8")
    # Padding keeps the data block 8-byte aligned, so readers may map it in place.
    text += b" " * (-len(text) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(text)))
        f.write(text)
        for raw in blobs:
            f.write(raw)


def read_safetensors(path):
    """Returns (name -> numpy array, metadata), validating the layout strictly."""
    with open(path, "rb") as f:
        blob = f.read()
    if len(blob) < 8:
        raise DvsError(f"{path}: too short for a safetensors file ({len(blob)} bytes)")
    (n,) = struct.unpack("<Q", blob[:8])
    if n > len(blob) - 8:
        raise DvsError(f"{path}: header length {n} exceeds the file ({len(blob)} bytes)")
    try:
        header = json.loads(blob[8:8 + n].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise DvsError(f"{path}: header is not JSON: {e}") from None
    if not isinstance(header, dict):
        raise DvsError(f"{path}: header is not a JSON object")
    metadata = header.pop("__metadata__", {})
    if not all(isinstance(k, str) and isinstance(v, str) for k, v in metadata.items()):
        raise DvsError(f"{path}: __metadata__ values must all be strings")
    data = blob[8 + n:]
    tensors = {}
    spans = []
    for name, info in header.items():
        try:
            dtype = DTYPES[info["dtype"]]
            shape = [int(s) for s in info["shape"]]
            begin, end = (int(o) for o in info["data_offsets"])
        except (KeyError, TypeError, ValueError):
            raise DvsError(f"{path}: tensor {name!r} has a malformed entry {info!r}") from None
        count = math.prod(shape)
        if end - begin != count * dtype.itemsize or begin < 0 or end > len(data):
            raise DvsError(f"{path}: tensor {name!r} offsets [{begin}, {end}) do not fit shape {shape} "
                           f"{info['dtype']} in a data block of {len(data)} bytes")
        tensors[name] = np.frombuffer(data, dtype=dtype, count=count, offset=begin).reshape(shape).copy()
        spans.append((begin, end, name))
    spans.sort()
    cursor = 0
    for begin, end, name in spans:
        if begin != cursor:
            raise DvsError(f"{path}: tensor {name!r} starts at {begin}, expected {cursor} (gap or overlap)")
        cursor = end
    if cursor != len(data):
        raise DvsError(f"{path}: {len(data) - cursor} trailing bytes after the last tensor")
    return tensors, metadata


# ----------------------------------------------------------------------------------------------
# Networks
# ----------------------------------------------------------------------------------------------

class SE(nn.Module):
    """Squeeze-and-Excitation (Hu et al.); on an (N, C) input the squeeze is the identity."""

    def __init__(self, channels, reduction):
        super().__init__()
        hidden = max(1, channels // reduction)
        self.fc1 = nn.Linear(channels, hidden)
        self.fc2 = nn.Linear(hidden, channels)

    def forward(self, x):
        s = x.mean(dim=tuple(range(2, x.dim()))) if x.dim() > 2 else x
        s = torch.sigmoid(self.fc2(F.relu(self.fc1(s))))
        return x * s.view(*s.shape, *([1] * (x.dim() - 2)))


class Block(nn.Module):
    """conv (or fc) -> bn -> prelu -> se, the unit every DeepVoxScene layer is made of."""

    def __init__(self, in_features, out_features, reduction, kernel=None):
        super().__init__()
        if kernel is None:
            self.fc = nn.Linear(in_features, out_features)
            self.bn = nn.BatchNorm1d(out_features, eps=1e-5, momentum=0.1)
        else:
            self.conv = nn.Conv3d(in_features, out_features, kernel)
            self.bn = nn.BatchNorm3d(out_features, eps=1e-5, momentum=0.1)
        self.prelu = nn.PReLU(out_features, 0.25)
        self.se = SE(out_features, reduction)

    def forward(self, x):
        x = self.conv(x) if hasattr(self, "conv") else self.fc(x)
        return self.se(self.prelu(self.bn(x)))


def extractor_sizes(grid):
    """Side lengths after block1, block2, pool, block3, block4, pool (valid 3^3 convs)."""
    sizes = [grid - 2, grid - 4, (grid - 4) // 2, (grid - 4) // 2 - 2, (grid - 4) // 2 - 4,
             ((grid - 4) // 2 - 4) // 2]
    if sizes[-1] < 1:
        raise DvsError(f"grid {grid} is too small for the extractor (sides {sizes})")
    return sizes


class Extractor(nn.Module):
    def __init__(self, grid, channels=(32, 32, 64, 64), fc=1024, r=16):
        super().__init__()
        c0, c1, c2, c3 = channels
        side = extractor_sizes(grid)[-1]
        self.block1 = Block(1, c0, r, kernel=3)
        self.block2 = Block(c0, c1, r, kernel=3)
        self.block3 = Block(c1, c2, r, kernel=3)
        self.block4 = Block(c2, c3, r, kernel=3)
        self.block5 = Block(c3 * side ** 3, fc, r)

    def forward(self, x):
        x = F.max_pool3d(self.block2(self.block1(x)), 2)
        x = F.max_pool3d(self.block4(self.block3(x)), 2)
        return self.block5(torch.flatten(x, 1))


class MSK(nn.Module):
    """MS_K DeepVoxScene: K extractors with separate weights, concatenated, one linear classifier."""

    def __init__(self, K, num_classes, grid=32, channels=(32, 32, 64, 64), fc=1024, r=16):
        super().__init__()
        self.K = K
        for k in range(K):
            setattr(self, f"scale{k}", Extractor(grid, channels, fc, r))
        self.classifier = nn.Linear(K * fc, num_classes)

    def forward(self, x):
        feats = [getattr(self, f"scale{k}")(x[:, k:k + 1]) for k in range(self.K)]
        return self.classifier(torch.cat(feats, dim=1))


class _Holder(nn.Module):
    """A named slot (`.conv` or `.fc`) so VoxNet's names follow the shared block{j} rule."""

    def __init__(self, **modules):
        super().__init__()
        for name, module in modules.items():
            setattr(self, name, module)


class VoxNet(nn.Module):
    """VoxNet (Maturana & Scherer 2015)."""

    def __init__(self, num_classes, grid=32, c=32, hidden=128):
        super().__init__()
        side = ((grid - 5) // 2 + 1 - 2) // 2
        if side < 1:
            raise DvsError(f"grid {grid} is too small for VoxNet")
        self.block1 = _Holder(conv=nn.Conv3d(1, c, 5, stride=2))
        self.block2 = _Holder(conv=nn.Conv3d(c, c, 3))
        self.block3 = _Holder(fc=nn.Linear(c * side ** 3, hidden))
        self.block4 = _Holder(fc=nn.Linear(hidden, num_classes))

    def forward(self, x):
        x = F.leaky_relu(self.block1.conv(x), 0.1)
        x = F.max_pool3d(F.leaky_relu(self.block2.conv(x), 0.1), 2)
        x = F.relu(self.block3.fc(torch.flatten(x, 1)))
        return self.block4.fc(x)


# A spec is the plain description of one network: what a checkpoint's metadata says about it.
PAPER_EXTRACTOR = {"grid": 32, "channels": [32, 32, 64, 64], "fc": 1024, "r": 16}
PAPER_VOXNET = {"grid": 32, "channels": [32], "fc": 128}
DEFAULT_VOXEL_SIZES = {"MS1_DVS": [0.1], "MS3_DVS": [0.05, 0.1, 0.15], "VoxNet": [0.1]}


def make_spec(model_type, num_classes, num_scales=None, grid=None, channels=None, fc=None, r=None):
    if model_type in ("MS1_DVS", "MS3_DVS", "MSK_DVS"):
        fixed = {"MS1_DVS": 1, "MS3_DVS": 3}.get(model_type)
        if fixed is not None and num_scales not in (None, fixed):
            raise DvsError(f"{model_type} has {fixed} scale(s), not {num_scales}")
        K = fixed if fixed is not None else num_scales
        if K is None or K < 1:
            raise DvsError("MSK_DVS needs the number of scales (--scales, or one voxel size per scale)")
        spec = dict(PAPER_EXTRACTOR, model_type=model_type, num_classes=num_classes, num_scales=K)
        if channels is not None and len(channels) != 4:
            raise DvsError(f"{model_type} needs 4 extractor channel counts, got {channels}")
    elif model_type == "VoxNet":
        spec = dict(PAPER_VOXNET, model_type=model_type, num_classes=num_classes, num_scales=1)
        if channels is not None and len(channels) != 1:
            raise DvsError(f"VoxNet needs 1 channel count, got {channels}")
    else:
        raise DvsError(f"unknown model type {model_type!r} (MS1_DVS, MS3_DVS, MSK_DVS, VoxNet)")
    for key, value in (("grid", grid), ("channels", channels), ("fc", fc), ("r", r)):
        if value is not None:
            if key == "r" and model_type == "VoxNet":
                raise DvsError("VoxNet has no SE blocks, so no SE reduction")
            spec[key] = list(value) if key == "channels" else int(value)
    if num_classes < 1:
        raise DvsError(f"num_classes must be positive, got {num_classes}")
    return spec


def build_model(spec):
    if spec["model_type"] == "VoxNet":
        return VoxNet(spec["num_classes"], spec["grid"], spec["channels"][0], spec["fc"])
    return MSK(spec["num_scales"], spec["num_classes"], spec["grid"], tuple(spec["channels"]),
               spec["fc"], spec["r"])


def spec_metadata(spec):
    """Architecture keys of a dvs checkpoint; num_scales onward are optional (paper sizes if absent)."""
    md = {"model_type": spec["model_type"], "num_classes": str(spec["num_classes"]),
          "grid_size": str(spec["grid"]), "input_channels": "1",
          "num_scales": str(spec["num_scales"]), "channels": _json(spec["channels"]),
          "fc_size": str(spec["fc"])}
    if "r" in spec:
        md["se_reduction"] = str(spec["r"])
    return md


def spec_from_metadata(md, where):
    try:
        model_type = md["model_type"]
        num_classes = int(md["num_classes"])
        if md.get("input_channels", "1") != "1":
            raise DvsError(f"{where}: input_channels {md['input_channels']} is not supported (only 1)")
        voxel_sizes = json.loads(md["voxel_sizes"]) if "voxel_sizes" in md else None
        num_scales = int(md["num_scales"]) if "num_scales" in md else None
        if num_scales is None and model_type == "MSK_DVS" and voxel_sizes is not None:
            num_scales = len(voxel_sizes)
        spec = make_spec(model_type, num_classes, num_scales,
                         int(md["grid_size"]) if "grid_size" in md else None,
                         json.loads(md["channels"]) if "channels" in md else None,
                         int(md["fc_size"]) if "fc_size" in md else None,
                         int(md["se_reduction"]) if "se_reduction" in md else None)
    except KeyError as e:
        raise DvsError(f"{where}: metadata lacks {e.args[0]!r}") from None
    except (ValueError, json.JSONDecodeError) as e:
        raise DvsError(f"{where}: malformed metadata: {e}") from None
    if voxel_sizes is not None and len(voxel_sizes) != spec["num_scales"]:
        raise DvsError(f"{where}: {len(voxel_sizes)} voxel sizes for {spec['num_scales']} scale(s)")
    return spec


def _json(value):
    return json.dumps(value, separators=(",", ":"))


def expected_shapes(spec):
    """name -> shape of every tensor a dvs checkpoint of this network holds."""
    return {k: list(v.shape) for k, v in build_model(spec).state_dict().items()
            if not k.endswith("num_batches_tracked")}


def randomize_(module, gen):
    """Non-default random values for every parameter and BN statistic, so tests see real numbers.
    Values are rounded to float32, so a float64 module computes the exact truth for float32 data."""
    def normal(t, std):
        t.copy_((torch.randn(t.shape, generator=gen, dtype=torch.float64) * std).float())

    def uniform(t, lo, hi):
        t.copy_((lo + (hi - lo) * torch.rand(t.shape, generator=gen, dtype=torch.float64)).float())

    with torch.no_grad():
        for m in module.modules():
            if isinstance(m, (nn.Conv3d, nn.ConvTranspose3d, nn.Linear)):
                fan_in = m.weight[0].numel() if not isinstance(m, nn.ConvTranspose3d) \
                    else m.weight.shape[0] * m.weight[0, 0].numel()
                normal(m.weight, 1.0 / math.sqrt(fan_in))
                if m.bias is not None:
                    normal(m.bias, 0.1)
            elif isinstance(m, (nn.BatchNorm1d, nn.BatchNorm3d)):
                uniform(m.weight, 0.5, 1.5)
                normal(m.bias, 0.1)
                normal(m.running_mean, 0.1)
                uniform(m.running_var, 0.5, 1.5)
            elif isinstance(m, nn.PReLU):
                uniform(m.weight, 0.0, 0.5)
    return module


def dvs_state(module):
    """The state_dict without num_batches_tracked, as float32 numpy arrays."""
    return {k: v.detach().cpu().float().numpy() for k, v in module.state_dict().items()
            if not k.endswith("num_batches_tracked")}


def check_against_spec(names_shapes, spec, where):
    expected = expected_shapes(spec)
    missing = sorted(set(expected) - set(names_shapes))
    unexpected = sorted(set(names_shapes) - set(expected))
    problems = []
    if missing:
        problems.append(f"missing {len(missing)} tensor(s): {', '.join(missing[:6])}"
                        + (" ..." if len(missing) > 6 else ""))
    if unexpected:
        problems.append(f"unexpected {len(unexpected)} tensor(s): {', '.join(unexpected[:6])}"
                        + (" ..." if len(unexpected) > 6 else ""))
    for name in sorted(set(expected) & set(names_shapes)):
        if list(names_shapes[name]) != expected[name]:
            problems.append(f"{name} has shape {list(names_shapes[name])}, {spec['model_type']} "
                            f"needs {expected[name]}")
    if problems:
        raise DvsError(f"{where} does not match {describe(spec)}: " + "; ".join(problems))


def describe(spec):
    if spec["model_type"] == "VoxNet":
        return (f"VoxNet(classes={spec['num_classes']}, grid={spec['grid']}, c={spec['channels'][0]}, "
                f"hidden={spec['fc']})")
    return (f"{spec['model_type']}(K={spec['num_scales']}, classes={spec['num_classes']}, grid={spec['grid']}, "
            f"channels={spec['channels']}, fc={spec['fc']}, r={spec['r']})")


# ----------------------------------------------------------------------------------------------
# dvs checkpoints
# ----------------------------------------------------------------------------------------------

def checkpoint_metadata(spec, class_names=None, voxel_sizes=None):
    if class_names is None:
        class_names = [f"class{i}" for i in range(spec["num_classes"])]
    if len(class_names) != spec["num_classes"]:
        raise DvsError(f"{len(class_names)} class names for {spec['num_classes']} classes")
    if voxel_sizes is None:
        voxel_sizes = DEFAULT_VOXEL_SIZES.get(spec["model_type"], [0.1] * spec["num_scales"])
    if len(voxel_sizes) != spec["num_scales"]:
        raise DvsError(f"{len(voxel_sizes)} voxel sizes for {spec['num_scales']} scale(s)")
    md = {"format": CHECKPOINT_FORMAT, "dvs_version": DVS_VERSION, "class_names": _json(list(class_names)),
          "voxel_sizes": _json([float(v) for v in voxel_sizes])}
    md.update(spec_metadata(spec))
    return md


def save_checkpoint(path, state, spec, class_names=None, voxel_sizes=None):
    state = {k: np.asarray(v) for k, v in state.items() if not k.endswith("num_batches_tracked")}
    check_against_spec({k: v.shape for k, v in state.items()}, spec, "state_dict")
    write_safetensors(path, {k: v.astype(np.float32) for k, v in state.items()},
                      checkpoint_metadata(spec, class_names, voxel_sizes))


def load_checkpoint(path):
    """Returns (state_dict of torch tensors with num_batches_tracked=0, spec, metadata)."""
    tensors, md = read_safetensors(path)
    if md.get("format") != CHECKPOINT_FORMAT:
        raise DvsError(f"{path}: __metadata__ format is {md.get('format')!r}, not {CHECKPOINT_FORMAT!r}")
    spec = spec_from_metadata(md, path)
    check_against_spec({k: v.shape for k, v in tensors.items()}, spec, path)
    for name, arr in tensors.items():
        if arr.dtype != np.float32:
            raise DvsError(f"{path}: tensor {name} is {arr.dtype}, checkpoints hold F32")
    model = build_model(spec)
    state = {}
    for name in model.state_dict():
        if name.endswith("num_batches_tracked"):
            state[name] = torch.zeros((), dtype=torch.long)
        else:
            state[name] = torch.from_numpy(tensors[name])
    return state, spec, md


def _load_torch_state(path):
    obj = torch.load(path, map_location="cpu")
    if isinstance(obj, nn.Module):
        obj = obj.state_dict()
    if isinstance(obj, dict):
        for key in ("state_dict", "model_state_dict", "model"):
            if key in obj and isinstance(obj[key], dict):
                obj = obj[key]
                break
    if not isinstance(obj, dict) or not all(torch.is_tensor(v) for v in obj.values()):
        raise DvsError(f"{path}: not a state_dict (a dict of tensors)")
    # Weights saved from nn.DataParallel carry a `module.` prefix on every name.
    if obj and all(k.startswith("module.") for k in obj):
        obj = {k[len("module."):]: v for k, v in obj.items()}
    return obj


def _parse_list(text, kind):
    if text is None:
        return None
    text = text.strip()
    try:
        items = json.loads(text) if text.startswith("[") else [s.strip() for s in text.split(",") if s.strip()]
        return [kind(v) for v in items]
    except (ValueError, json.JSONDecodeError):
        raise DvsError(f"cannot read {text!r} as a list") from None


def cmd_to_dvs(args):
    state = _load_torch_state(args.state_dict)
    voxel_sizes = _parse_list(args.voxel_sizes, float)
    class_names = _parse_list(args.class_names, str)
    scales = args.scales
    if scales is None and args.model_type == "MSK_DVS" and voxel_sizes:
        scales = len(voxel_sizes)
    spec = make_spec(args.model_type, args.classes, scales, args.grid, _parse_list(args.channels, int),
                     args.fc, args.se_reduction)
    for name, t in state.items():
        if not name.endswith("num_batches_tracked") and not t.is_floating_point():
            raise DvsError(f"{args.state_dict}: tensor {name} is {t.dtype}, expected floating point")
    save_checkpoint(args.out, {k: v.detach().float().numpy() for k, v in state.items()}, spec,
                    class_names, voxel_sizes)
    print(f"wrote {args.out}: {describe(spec)}, {len(expected_shapes(spec))} tensors")


def cmd_from_dvs(args):
    state, spec, _ = load_checkpoint(args.checkpoint)
    build_model(spec).load_state_dict(state, strict=True)
    torch.save(state, args.out)
    print(f"wrote {args.out}: {describe(spec)}")


# ----------------------------------------------------------------------------------------------
# Fixtures
# ----------------------------------------------------------------------------------------------

COMMON_MD = {
    "generator": "tools/torch_reference.py fixtures",
    "fixture_version": FIXTURE_VERSION,
    "torch_version": torch.__version__,
    "compute": "float64 from float32-representable inputs and parameters; stored as float32",
    "layout": "PyTorch: activations N,C,D,H,W; Conv3d weight O,I,kD,kH,kW; ConvTranspose3d weight "
              "I,O,kD,kH,kW; Linear weight out,in",
}
BN_MD = "eps=1e-5 momentum=0.1; train: biased batch variance normalises, running_var takes the " \
        "unbiased one (n/(n-1)); running = (1-momentum)*running + momentum*batch"
ADAM_MD = "torch.optim.Adam lr=1e-3 betas=(0.9,0.999) eps=1e-8 no weight decay: m=b1*m+(1-b1)*g; " \
          "v=b2*v+(1-b2)*g^2; p -= lr/(1-b1^t) * m / (sqrt(v)/sqrt(1-b2^t) + eps)"


def _f32(t):
    return t.detach().cpu().to(torch.float32).numpy()


def _shape(t):
    return _json(list(t.shape))


def occupancy(gen, shape, fraction):
    """0/1 float64 tensor, float32-exact by construction."""
    return (torch.rand(shape, generator=gen, dtype=torch.float64) < fraction).double()


def net_sequence(model, x, labels):
    """The train/eval sequence a network fixture records; model is float64 with its initial params."""
    out = {}
    model.eval()
    with torch.no_grad():
        out["logits_eval"] = model(x)
    model.train()
    loss_fn = nn.CrossEntropyLoss(ignore_index=-1)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3, betas=(0.9, 0.999), eps=1e-8)
    logits = model(x)
    loss = loss_fn(logits, labels)
    loss.backward()
    out["logits_train"] = logits
    out["loss"] = loss.reshape(1)
    for name, p in model.named_parameters():
        out[f"grad.{name}"] = p.grad.clone()
    for name, b in model.named_buffers():
        if not name.endswith("num_batches_tracked"):
            out[f"state_after.{name}"] = b.clone()
    opt.step()
    for name, p in model.named_parameters():
        out[f"adam1.{name}"] = p.detach().clone()
    opt.zero_grad()
    logits2 = model(x)
    loss2 = loss_fn(logits2, labels)
    loss2.backward()
    out["logits_train2"] = logits2
    out["loss2"] = loss2.reshape(1)
    for name, b in model.named_buffers():
        if not name.endswith("num_batches_tracked"):
            out[f"state_after2.{name}"] = b.clone()
    opt.step()
    for name, p in model.named_parameters():
        out[f"adam2.{name}"] = p.detach().clone()
    return out


NET_FIXTURES = {
    "net_tiny_ms2": dict(spec=make_spec("MSK_DVS", 3, 2, grid=20, channels=[4, 4, 8, 8], fc=16, r=2), seed=101),
    "net_tiny_ms1": dict(spec=make_spec("MS1_DVS", 3, grid=20, channels=[4, 4, 8, 8], fc=16, r=2), seed=102),
    "net_tiny_voxnet": dict(spec=make_spec("VoxNet", 3, grid=16, channels=[8], fc=16), seed=103),
}
NET_BATCH = 4


def net_inputs(spec, seed):
    gen = torch.Generator().manual_seed(seed)
    model = randomize_(build_model(spec).double(), gen)
    G, K = spec["grid"], spec["num_scales"]
    x = occupancy(gen, (NET_BATCH, K, G, G, G), 0.2)
    labels = torch.randint(0, spec["num_classes"], (NET_BATCH,), generator=gen)
    labels[1] = -1
    return model, x, labels


def pool_inputs_have_ties(model, x):
    """True if a max-pool window in a train-mode forward holds two equal maxima, which would make
    the routed gradient depend on the implementation's scan order."""
    probe = copy.deepcopy(model).train()
    if isinstance(probe, VoxNet):
        pooled = [probe.block2.conv]  # LeakyReLU between is strictly increasing: ties are kept as they are
    else:
        pooled = [getattr(probe, f"scale{k}").block2 for k in range(probe.K)] + \
                 [getattr(probe, f"scale{k}").block4 for k in range(probe.K)]
    found = []
    for m in pooled:
        m.register_forward_hook(lambda mod, inp, out: found.append(_has_pool_ties(out)))
    with torch.no_grad():
        probe(x)
    return any(found)


def net_fixture(name):
    spec, seed = NET_FIXTURES[name]["spec"], NET_FIXTURES[name]["seed"]
    model, x, labels = net_inputs(spec, seed)
    if pool_inputs_have_ties(model, x):
        raise DvsError(f"{name}: a max-pool window has tied maxima; choose another seed")
    tensors = {f"param.{k}": _f32(v) for k, v in model.state_dict().items()
               if not k.endswith("num_batches_tracked")}
    tensors["input"] = _f32(x)
    tensors["labels"] = labels.to(torch.int32).numpy()
    for k, v in net_sequence(model, x, labels).items():
        tensors[k] = _f32(v)
    md = dict(COMMON_MD, kind="network", case=name, description=describe(spec), seed=str(seed),
              batch=str(NET_BATCH), input_shape=_shape(x), bn=BN_MD, optimizer=ADAM_MD,
              loss="nn.CrossEntropyLoss(ignore_index=-1): mean over samples whose label is not -1; "
                   "ignored samples still enter the BatchNorm batch statistics",
              flatten="torch.flatten(x, 1) of N,C,D,H,W: feature index c*D*H*W + d*H*W + h*W + w",
              sequence="logits_eval (eval, initial params); train forward -> logits_train, loss, grad.*, "
                       "state_after.*; Adam step -> adam1.*; zero_grad; train forward on the same batch -> "
                       "logits_train2, loss2, state_after2.*; Adam step -> adam2.*")
    md.update(spec_metadata(spec))
    zero = bn_fed_biases(model)
    if zero:
        md["zero_grad_params"] = _json(zero)
        md["zero_grad_note"] = (
            "these biases feed a train-mode BatchNorm, which subtracts the batch mean, so their true "
            "gradient is 0 (stored grad.* is float64 noise, |g| < 1e-12) and the true Adam step is ~0; "
            "a float32 implementation gets |g| ~ 1e-8 ~ eps, so its Adam step is anywhere in [-lr, lr]: "
            "compare grad.* with an absolute tolerance and adamN.* to within N*lr of param.*; "
            "state_after2.<block>.bn.running_mean carries momentum * (adam1.bias - param.bias) of that "
            "noise, so compare it after subtracting 0.1 * (adam1.<bias> - param.<bias>) on each side")
    return tensors, md


def bn_fed_biases(model):
    """Names of the conv/fc biases whose output goes straight into BatchNorm."""
    return [f"{name}.{'conv' if hasattr(m, 'conv') else 'fc'}.bias" for name, m in model.named_modules()
            if isinstance(m, Block)]


class PoolUnpool(nn.Module):
    def forward(self, x):
        y, idx = F.max_pool3d(x, 2, return_indices=True)
        self.indices = idx
        return F.max_unpool3d(y, idx, 2, output_size=x.shape[2:])


class Softmax1(nn.Module):
    def forward(self, x):
        return F.softmax(x, dim=1)


class FlattenLinear(nn.Module):
    def __init__(self, i, o):
        super().__init__()
        self.fc = nn.Linear(i, o)

    def forward(self, x):
        return self.fc(torch.flatten(x, 1))


class Activation(nn.Module):
    def __init__(self, fn, text):
        super().__init__()
        self.fn, self.text = fn, text

    def forward(self, x):
        return self.fn(x)


# case -> (module factory, input shape, one-line description)
LAYER_CASES = {
    "conv_k3": (lambda: nn.Conv3d(2, 3, 3), (2, 2, 5, 5, 5), "Conv3d(2, 3, kernel 3)"),
    "conv_k3_s2_p1": (lambda: nn.Conv3d(2, 3, 3, stride=2, padding=1), (2, 2, 6, 6, 6),
                      "Conv3d(2, 3, kernel 3, stride 2, padding 1)"),
    "conv_k5_s2": (lambda: nn.Conv3d(1, 4, 5, stride=2), (2, 1, 9, 9, 9), "Conv3d(1, 4, kernel 5, stride 2)"),
    "deconv_k3_s2_p1": (lambda: nn.ConvTranspose3d(3, 2, 3, stride=2, padding=1), (2, 3, 3, 3, 3),
                        "ConvTranspose3d(3, 2, kernel 3, stride 2, padding 1), output_padding 0"),
    "deconv_k2_s2": (lambda: nn.ConvTranspose3d(2, 3, 2, stride=2), (2, 2, 3, 3, 3),
                     "ConvTranspose3d(2, 3, kernel 2, stride 2)"),
    "fc_map": (lambda: FlattenLinear(54, 5), (3, 2, 3, 3, 3),
               "Linear(54, 5) on torch.flatten(x, 1) of N,C,D,H,W (params named fc.weight, fc.bias)"),
    "fc_vec": (lambda: nn.Linear(6, 4), (3, 6), "Linear(6, 4)"),
    "maxpool2_odd": (lambda: nn.MaxPool3d(2), (2, 3, 5, 5, 5), "MaxPool3d(2): odd side 5 -> 2, last plane dropped"),
    "maxpool_unpool": (lambda: PoolUnpool(), (2, 3, 4, 4, 4),
                       "MaxPool3d(2, return_indices) then MaxUnpool3d(2); output is the unpooled tensor"),
    "relu": (lambda: Activation(F.relu, "relu"), (2, 3, 3, 3, 3), "ReLU"),
    "leaky_relu": (lambda: Activation(lambda x: F.leaky_relu(x, 0.1), "leaky"), (2, 3, 3, 3, 3),
                   "LeakyReLU(negative_slope 0.1)"),
    "prelu": (lambda: nn.PReLU(3, 0.25), (2, 3, 3, 3, 3), "PReLU(3), one random slope per channel"),
    "softmax": (lambda: Softmax1(), (3, 5), "softmax over dim 1"),
    "batchnorm3d": (lambda: nn.BatchNorm3d(3, eps=1e-5, momentum=0.1), (4, 3, 3, 3, 3), "BatchNorm3d(3)"),
    "batchnorm1d": (lambda: nn.BatchNorm1d(6, eps=1e-5, momentum=0.1), (5, 6), "BatchNorm1d(6)"),
    "se_map": (lambda: SE(4, 2), (2, 4, 3, 3, 3), "SE(C=4, r=2): mean over D,H,W -> fc1 -> ReLU -> fc2 -> sigmoid"),
    "se_vec": (lambda: SE(8, 4), (3, 8), "SE(C=8, r=4) on (N, C): squeeze is the identity"),
}
LAYER_SEED = 200


def layer_inputs(case):
    factory, in_shape, _ = LAYER_CASES[case]
    # One seed per case, so adding a case never changes the others.
    seed = LAYER_SEED + int(hashlib.sha256(case.encode()).hexdigest()[:6], 16) % 100000
    gen = torch.Generator().manual_seed(seed)
    module = randomize_(factory().double(), gen)
    x = torch.randn(in_shape, generator=gen, dtype=torch.float64).float().double()
    return module, x, gen, seed


def layer_sequence(module, x, upstream):
    out = {}
    eval_copy = copy.deepcopy(module).eval()
    with torch.no_grad():
        out["output_eval"] = eval_copy(x)
    module.train()
    xg = x.clone().requires_grad_(True)
    y = module(xg)
    (y * upstream).sum().backward()
    out["output_train"] = y
    out["grad_input"] = xg.grad
    for name, p in module.named_parameters():
        out[f"grad.{name}"] = p.grad
    for name, b in module.named_buffers():
        if not name.endswith("num_batches_tracked"):
            out[f"state_after.{name}"] = b
    if isinstance(module, PoolUnpool):
        out["indices"] = module.indices
    return out


def _has_pool_ties(x):
    N, C, D, H, W = x.shape
    d, h, w = D // 2 * 2, H // 2 * 2, W // 2 * 2
    win = x[:, :, :d, :h, :w].reshape(N, C, d // 2, 2, h // 2, 2, w // 2, 2).permute(0, 1, 2, 4, 6, 3, 5, 7)
    win = win.reshape(-1, 8)
    top2 = win.topk(2, dim=1).values
    return bool((top2[:, 0] == top2[:, 1]).any())


def layer_fixture(case):
    module, x, gen, seed = layer_inputs(case)
    if case.startswith("maxpool") and _has_pool_ties(x):
        raise DvsError(f"{case}: input has tied maxima; choose another seed")
    with torch.no_grad():
        out_shape = copy.deepcopy(module).eval()(x).shape
    upstream = torch.randn(out_shape, generator=gen, dtype=torch.float64).float().double()
    tensors = {f"param.{k}": _f32(v) for k, v in module.state_dict().items()
               if not k.endswith("num_batches_tracked")}
    tensors["input"] = _f32(x)
    tensors["upstream"] = _f32(upstream)
    for k, v in layer_sequence(module, x, upstream).items():
        tensors[k] = v.numpy() if k == "indices" else _f32(v)
    md = dict(COMMON_MD, kind="layer", case=case, layer=LAYER_CASES[case][2], seed=str(seed),
              input_shape=_shape(x), output_shape=_json(list(out_shape)),
              grads="grad_input = d(sum(output_train * upstream))/d input; grad.<param> likewise")
    if "batchnorm" in case:
        md["bn"] = BN_MD
        md["modes"] = "output_train uses batch statistics, output_eval the initial running statistics"
    else:
        md["modes"] = "the layer has no train/eval difference: output_train == output_eval"
    if case == "maxpool_unpool":
        md["indices"] = "I64 argmax of each 2x2x2 window as a flat index into the input's D*H*W per (n, c)"
    return tensors, md


def cross_entropy_fixture():
    seed = 300
    gen = torch.Generator().manual_seed(seed)
    logits = torch.randn((5, 4), generator=gen, dtype=torch.float64).float().double().requires_grad_(True)
    labels = torch.randint(0, 4, (5,), generator=gen)
    labels[2] = -1
    loss = nn.CrossEntropyLoss(ignore_index=-1)(logits, labels)
    loss.backward()
    tensors = {"input": _f32(logits), "labels": labels.to(torch.int32).numpy(), "loss": _f32(loss.reshape(1)),
               "grad_input": _f32(logits.grad)}
    md = dict(COMMON_MD, kind="layer", case="cross_entropy", seed=str(seed), input_shape="[5,4]",
              layer="nn.CrossEntropyLoss(ignore_index=-1) on logits (N, classes): log-softmax, mean over "
                    "samples whose label is not -1",
              grads="grad_input = d loss / d input (the ignored row is zero)")
    return tensors, md


def all_fixtures():
    """name -> (tensors, metadata) for every fixture file, in a fixed order."""
    yield from ((n, net_fixture(n)) for n in NET_FIXTURES)
    yield from ((f"layer_{c}", layer_fixture(c)) for c in LAYER_CASES)
    yield "layer_cross_entropy", cross_entropy_fixture()


def ckpt_fixture():
    """The tiny MS2 network's initial parameters as a real dvs checkpoint, for the C++ loader."""
    model, _, _ = net_inputs(NET_FIXTURES["net_tiny_ms2"]["spec"], NET_FIXTURES["net_tiny_ms2"]["seed"])
    return dvs_state(model), NET_FIXTURES["net_tiny_ms2"]["spec"]


def cmd_fixtures(args):
    torch.set_num_threads(1)
    os.makedirs(args.out, exist_ok=True)
    total = 0
    for name, (tensors, md) in all_fixtures():
        path = os.path.join(args.out, f"{name}.safetensors")
        write_safetensors(path, tensors, md)
        total += os.path.getsize(path)
        print(f"{path}: {len(tensors)} tensors, {os.path.getsize(path)} bytes")
    state, spec = ckpt_fixture()
    path = os.path.join(args.out, "ckpt_tiny_ms2.safetensors")
    save_checkpoint(path, state, spec, ["ground", "building", "pole"], [0.05, 0.1])
    total += os.path.getsize(path)
    print(f"{path}: dvs checkpoint, {os.path.getsize(path)} bytes")
    print(f"total {total} bytes")


# ----------------------------------------------------------------------------------------------
# check-forward and time
# ----------------------------------------------------------------------------------------------

def scene_grids(gen, n, voxel_sizes, grid):
    """Occupancy grids of a synthetic street scene (tilted ground, a wall, a pole, a ball) around
    n random centres, one grid per voxel size; voxel = floor((p - c) / d) + grid/2, as dvs does."""
    out = np.zeros((n, len(voxel_sizes), grid, grid, grid), dtype=np.uint8)
    rng = np.random.default_rng(int(torch.randint(0, 2 ** 31, (1,), generator=gen)))
    for i in range(n):
        half = max(voxel_sizes) * grid / 2
        u = rng.uniform(-half, half, size=(60000, 2))
        slope = rng.normal(0, 0.02, size=2)
        ground = np.c_[u, u @ slope + rng.normal(0, 0.003, len(u))]
        wall_x, wall_y = rng.uniform(-0.5, 0.5, 2) * half
        w = rng.uniform([wall_y - 0.6, 0], [wall_y + 0.6, 1.0], size=(20000, 2))
        wall = np.c_[np.full(len(w), wall_x), w]
        t = rng.uniform(0, 2 * np.pi, 3000)
        pole = np.c_[0.06 * np.cos(t) + rng.uniform(-half, half) / 2, 0.06 * np.sin(t), rng.uniform(0, half, 3000)]
        s = rng.normal(size=(5000, 3))
        ball = s / np.linalg.norm(s, axis=1, keepdims=True) * 0.2 + rng.uniform(-half, half, 3) / 2
        pts = np.concatenate([ground, wall, pole, ball])
        centre = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(0.0, 1.0)])
        for k, d in enumerate(voxel_sizes):
            idx = np.floor((pts - centre) / d).astype(np.int64) + grid // 2
            keep = np.all((idx >= 0) & (idx < grid), axis=1)
            idx = idx[keep]
            out[i, k, idx[:, 0], idx[:, 1], idx[:, 2]] = 1
    return out


def max_rel_error(a, b):
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    denom = np.maximum(np.abs(b), 1e-3 * np.abs(b).max())
    return float((np.abs(a - b) / denom).max())


def full_spec(model, classes):
    return make_spec({"ms3": "MS3_DVS", "ms1": "MS1_DVS", "voxnet": "VoxNet"}[model], classes)


def cmd_check_forward(args):
    torch.set_num_threads(args.threads)
    spec = full_spec(args.model, args.classes)
    gen = torch.Generator().manual_seed(args.seed)
    model = randomize_(build_model(spec), gen).eval()
    voxel_sizes = DEFAULT_VOXEL_SIZES[spec["model_type"]]
    grids = scene_grids(gen, args.batch, voxel_sizes, spec["grid"])
    print(f"{describe(spec)}: grids {list(grids.shape)} uint8, occupancy "
          f"{100 * grids.mean():.2f} % (per scale: "
          f"{', '.join(f'{100 * grids[:, k].mean():.2f}' for k in range(grids.shape[1]))})")
    with tempfile.TemporaryDirectory(prefix="dvs-check-") as tmp:
        folder = args.keep or tmp
        os.makedirs(folder, exist_ok=True)
        ckpt, gpath, lpath = (os.path.join(folder, f) for f in ("model.safetensors", "grids.npy", "logits.npy"))
        save_checkpoint(ckpt, dvs_state(model), spec, None, voxel_sizes)
        np.save(gpath, grids)
        cmd = [args.dvs, "forward", "--model", ckpt, "--grids", gpath, "--out", lpath]
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=args.timeout)
        except (OSError, subprocess.TimeoutExpired) as e:
            raise DvsError(f"cannot run {args.dvs}: {e}") from None
        t_dvs = time.perf_counter() - t0
        if proc.returncode != 0:
            print(f"dvs forward failed (exit {proc.returncode}):\n{proc.stdout}{proc.stderr}", file=sys.stderr)
            return 1
        got = np.load(lpath)
    with torch.no_grad():
        # PyTorch's own float32 result shows what this metric gives a correct float32 implementation.
        base = model(torch.from_numpy(grids).float()).numpy()
        t0 = time.perf_counter()
        want = model.double()(torch.from_numpy(grids).double()).numpy()
        t_ref = time.perf_counter() - t0
    if got.shape != want.shape or got.dtype != np.float32:
        print(f"dvs forward wrote {got.dtype} {list(got.shape)}, expected float32 {list(want.shape)}",
              file=sys.stderr)
        return 1
    err = max_rel_error(got, want)
    ok = err <= args.tolerance
    print(f"dvs forward {t_dvs:.2f} s (whole process), PyTorch float64 reference {t_ref:.2f} s")
    print(f"logits range [{want.min():.4g}, {want.max():.4g}]; PyTorch float32 max relative error "
          f"{max_rel_error(base, want):.3e}")
    print(f"dvs forward max relative error {err:.3e} (tolerance {args.tolerance:g}): {'PASS' if ok else 'FAIL'}")
    return 0 if ok else 1


def measure_rates(name, classes, batch, iters):
    """Median samples/s of evaluation inference and of a training step (forward, cross-entropy,
    backward, Adam) of the full-size network `name` on street-like occupancy grids."""
    spec = full_spec(name, classes)
    gen = torch.Generator().manual_seed(1)
    model = randomize_(build_model(spec), gen)
    voxel_sizes = [0.05, 0.10, 0.15] if spec["num_scales"] == 3 else [0.1] * spec["num_scales"]
    x = torch.from_numpy(scene_grids(gen, batch, voxel_sizes, spec["grid"])).float()
    labels = torch.randint(0, spec["num_classes"], (batch,), generator=gen)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    loss_fn = nn.CrossEntropyLoss(ignore_index=-1)

    def infer():
        with torch.no_grad():
            model.eval()(x)

    def train():
        opt.zero_grad()
        loss_fn(model.train()(x), labels).backward()
        opt.step()

    rates = {}
    for label, fn in (("infer", infer), ("train", train)):
        fn()  # the first call allocates and picks kernels
        times = []
        for _ in range(iters):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
        rates[label] = batch / sorted(times)[len(times) // 2]
    return spec, rates


def cmd_time(args):
    torch.set_num_threads(args.threads)
    for name in args.models.split(","):
        spec, rates = measure_rates(name, args.classes, args.batch, args.iters)
        for label, key in (("inference", "infer"), ("training step", "train")):
            print(f"{spec['model_type']} {label}: batch {args.batch}, {args.threads} thread(s): "
                  f"{rates[key]:.2f} samples/s (median of {args.iters})")


# ----------------------------------------------------------------------------------------------
# selftest
# ----------------------------------------------------------------------------------------------

def _compare(stored, recomputed, where, tol):
    worst = 0.0
    for name in sorted(recomputed):
        if name not in stored:
            raise DvsError(f"{where}: fixture lacks {name}")
        got, want = stored[name], recomputed[name]
        if list(got.shape) != list(want.shape):
            raise DvsError(f"{where}: {name} has shape {list(got.shape)}, recomputed {list(want.shape)}")
        if got.dtype.kind in "iu":
            if not np.array_equal(got, want):
                raise DvsError(f"{where}: {name} differs")
            continue
        err = max_rel_error(got, want) if want.size else 0.0
        worst = max(worst, err)
        if err > tol:
            raise DvsError(f"{where}: {name} differs from the recomputed value (max rel. error {err:.3e})")
    extra = sorted(set(stored) - set(recomputed))
    if extra:
        raise DvsError(f"{where}: unexpected tensors {extra}")
    return worst


def _load_params(module, tensors, dtype):
    state = module.state_dict()
    for name in state:
        if not name.endswith("num_batches_tracked"):
            state[name] = torch.from_numpy(tensors[f"param.{name}"]).to(dtype)
    module.load_state_dict(state)
    return module.to(dtype)


def replay_fixture(tensors, md, dtype):
    """Recomputes every stored output from the fixture's own params and inputs."""
    torch_of = lambda name: torch.from_numpy(tensors[name]).to(dtype)
    out = {k: v for k, v in tensors.items() if k.startswith("param.") or k in ("input", "labels", "upstream")}
    if md["kind"] == "network":
        spec = spec_from_metadata(md, md["case"])
        model = _load_params(build_model(spec), tensors, dtype)
        labels = torch.from_numpy(tensors["labels"]).long()
        seq = net_sequence(model, torch_of("input"), labels)
    elif md["case"] == "cross_entropy":
        logits = torch_of("input").requires_grad_(True)
        loss = nn.CrossEntropyLoss(ignore_index=-1)(logits, torch.from_numpy(tensors["labels"]).long())
        loss.backward()
        seq = {"loss": loss.reshape(1), "grad_input": logits.grad}
    else:
        module = _load_params(LAYER_CASES[md["case"]][0](), tensors, dtype)
        seq = layer_sequence(module, torch_of("input"), torch_of("upstream"))
    for k, v in seq.items():
        out[k] = v.numpy() if k == "indices" else v.detach().to(torch.float32).numpy()
    return out


def cmd_selftest(args):
    torch.set_num_threads(1)
    failures = 0

    def check(label, fn):
        nonlocal failures
        try:
            note = fn()
            print(f"ok   {label}" + (f": {note}" if note else ""))
        except (DvsError, AssertionError) as e:
            failures += 1
            print(f"FAIL {label}: {e}")

    names = sorted(f for f in os.listdir(args.fixtures) if f.endswith(".safetensors"))
    expected = [f"{n}.safetensors" for n in
                [*NET_FIXTURES, *(f"layer_{c}" for c in LAYER_CASES), "layer_cross_entropy", "ckpt_tiny_ms2"]]
    check("fixture set complete", lambda: _assert(sorted(expected) == names,
                                                  f"missing {sorted(set(expected) - set(names))}, "
                                                  f"extra {sorted(set(names) - set(expected))}"))

    def replay(path):
        tensors, md = read_safetensors(path)
        _check_layout(path)
        # Same float64 maths from the stored float32 values: agreement to float32 rounding.
        worst64 = _compare(tensors, replay_fixture(tensors, md, torch.float64), path, 1e-6)
        # Float32 PyTorch shows how far a correct float32 implementation lands from the truth.
        skip = set(json.loads(md.get("zero_grad_params", "[]")))
        f32 = replay_fixture(tensors, md, torch.float32)
        for name in skip:
            # Remove the bias noise's trace from the second running mean (see zero_grad_note).
            mean = "state_after2." + name.rsplit(".", 2)[0] + ".bn.running_mean"
            f32[mean] = f32[mean] - 0.1 * (f32[f"adam1.{name}"] - tensors[f"param.{name}"])
            tensors[mean] = tensors[mean] - 0.1 * (tensors[f"adam1.{name}"] - tensors[f"param.{name}"])
        worst32, where32 = max_float32_error(tensors, f32, skip)
        worst_max, where_max = max_float32_error(tensors, f32, skip, max_rel_error)
        note = (f"float64 replay max-rel {worst64:.1e}; float32 PyTorch norm-rel {worst32:.1e} ({where32}), "
                f"max-rel {worst_max:.1e} ({where_max})")
        for name in skip:
            # The one rule for the zero-gradient biases: any float32 step stays within lr per step.
            for step in (1, 2):
                moved = np.abs(f32[f"adam{step}.{name}"] - tensors[f"param.{name}"]).max()
                _assert(moved <= step * 1e-3 * (1 + 1e-5), f"adam{step}.{name} moved {moved:.3e} > {step}*lr")
            _assert(np.abs(tensors[f"grad.{name}"]).max() < 1e-12, f"grad.{name} is not ~0")
        return note + (f"; {len(skip)} zero-gradient biases within lr per Adam step" if skip else "")

    for name in names:
        if name.startswith("ckpt_"):
            continue
        check(f"replay {name}", lambda p=os.path.join(args.fixtures, name): replay(p))

    def ckpt_matches():
        path = os.path.join(args.fixtures, "ckpt_tiny_ms2.safetensors")
        state, spec, md = load_checkpoint(path)
        fixture, _ = read_safetensors(os.path.join(args.fixtures, "net_tiny_ms2.safetensors"))
        for name, t in state.items():
            if not name.endswith("num_batches_tracked"):
                _assert(np.array_equal(t.numpy(), fixture[f"param.{name}"]), f"{name} differs from the fixture")
        _assert(md["class_names"] == '["ground","building","pole"]', md["class_names"])
        return f"{len(state)} entries equal net_tiny_ms2 param.*"

    check("ckpt_tiny_ms2 loads and equals net_tiny_ms2's params", ckpt_matches)
    check("to-dvs/from-dvs round trips", _roundtrip_tests)
    check("checkpoint errors are clear", _error_tests)
    check("fixtures regenerate byte for byte", lambda: _regenerate_test(args.fixtures))
    print("selftest: " + ("all passed" if failures == 0 else f"{failures} failure(s)"))
    return 1 if failures else 0


def _assert(cond, message):
    if not cond:
        raise AssertionError(message)


def norm_rel_error(a, b):
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-30))


def max_float32_error(stored, recomputed, skip=(), metric=None):
    """(worst error, its tensor) over the outputs, leaving out the names in skip. The default
    ||a-b||/||b|| suits gradients, whose small entries carry BatchNorm's cancellation error."""
    metric = metric or norm_rel_error
    errs = [(metric(recomputed[k], stored[k]), k) for k in recomputed
            if stored[k].dtype == np.float32 and stored[k].size and not k.startswith("param.")
            and k not in ("input", "upstream") and k.split(".", 1)[-1] not in skip]
    return max(errs, default=(0.0, "-"))


def _check_layout(path):
    with open(path, "rb") as f:
        blob = f.read()
    (n,) = struct.unpack("<Q", blob[:8])
    _assert(n % 8 == 0, f"{path}: header length {n} is not a multiple of 8")
    header = json.loads(blob[8:8 + n])
    header.pop("__metadata__")
    order = sorted(header, key=lambda k: header[k]["data_offsets"][0])
    _assert(order == sorted(header), f"{path}: tensors are not laid out in sorted-name order")


def _roundtrip_tests():
    specs = [NET_FIXTURES[n]["spec"] for n in NET_FIXTURES] + [full_spec("ms1", 9), full_spec("voxnet", 9),
                                                                make_spec("MSK_DVS", 5, 2, grid=24,
                                                                          channels=[2, 3, 4, 5], fc=8, r=4)]
    with tempfile.TemporaryDirectory(prefix="dvs-selftest-") as tmp:
        for i, spec in enumerate(specs):
            gen = torch.Generator().manual_seed(500 + i)
            original = randomize_(build_model(spec), gen).state_dict()
            pt, st, pt2, st2 = (os.path.join(tmp, f"{i}{s}") for s in ("a.pt", "b.safetensors", "c.pt",
                                                                       "d.safetensors"))
            torch.save(original, pt)
            argv = ["to-dvs", pt, st, "--model-type", spec["model_type"], "--classes", str(spec["num_classes"]),
                    "--grid", str(spec["grid"]), "--channels", _json(spec["channels"]), "--fc", str(spec["fc"])]
            if "r" in spec:
                argv += ["--se-reduction", str(spec["r"])]
            if spec["model_type"] == "MSK_DVS":
                argv += ["--scales", str(spec["num_scales"])]
            _run_cli(argv)
            _run_cli(["from-dvs", st, pt2])
            back = torch.load(pt2)
            _assert(list(back) == list(original), f"{describe(spec)}: names or order changed")
            for name, t in original.items():
                _assert(back[name].dtype == t.dtype and torch.equal(back[name], t) if
                        not name.endswith("num_batches_tracked") else int(back[name]) == 0,
                        f"{describe(spec)}: {name} changed in the round trip")
            model = build_model(spec)
            model.load_state_dict(back, strict=True)
            # A second pass must give the same bytes: the writer is deterministic.
            argv[1:3] = [pt2, st2]
            _run_cli(argv)
            with open(st, "rb") as a, open(st2, "rb") as b:
                _assert(a.read() == b.read(), f"{describe(spec)}: re-conversion changed the file")
            # Training scripts often save {"state_dict": ...} from nn.DataParallel (`module.` names).
            torch.save({"epoch": 3, "state_dict": {f"module.{k}": v for k, v in original.items()}}, pt2)
            _run_cli(argv)
            with open(st, "rb") as a, open(st2, "rb") as b:
                _assert(a.read() == b.read(), f"{describe(spec)}: a wrapped DataParallel state_dict converts differently")
    return f"{len(specs)} networks, bit-exact, also from a wrapped DataParallel state_dict"


def _error_tests():
    spec = NET_FIXTURES["net_tiny_ms1"]["spec"]
    good = dvs_state(randomize_(build_model(spec), torch.Generator().manual_seed(7)))
    with tempfile.TemporaryDirectory(prefix="dvs-selftest-") as tmp:
        path = os.path.join(tmp, "x.safetensors")

        def expect_error(fragment, tensors, md):
            write_safetensors(path, tensors, md)
            try:
                load_checkpoint(path)
            except DvsError as e:
                _assert(fragment in str(e), f"error {str(e)!r} does not mention {fragment!r}")
                return
            raise AssertionError(f"a checkpoint with {fragment!r} wrong loaded without error")

        md = checkpoint_metadata(spec)
        bad = dict(good, **{"scale0.block2.conv.weight": np.zeros((4, 4, 3, 3, 2), np.float32)})
        expect_error("scale0.block2.conv.weight has shape [4, 4, 3, 3, 2]", bad, md)
        bad = {k: v for k, v in good.items() if k != "classifier.bias"}
        expect_error("missing 1 tensor(s): classifier.bias", bad, md)
        expect_error("unexpected 1 tensor(s): extra", dict(good, extra=np.zeros(1, np.float32)), md)
        expect_error("lacks 'model_type'", good, {k: v for k, v in md.items() if k != "model_type"})
        expect_error("not 'dvs-checkpoint'", good, dict(md, format="other"))
        expect_error("classifier.weight has shape [3, 16], MS1_DVS needs [4, 16]", good, dict(md, num_classes="4"))
        expect_error("is int32", dict(good, **{"classifier.bias": np.zeros(3, np.int32)}), md)
        # Truncating the data block must be caught by the reader, not read as garbage.
        write_safetensors(path, good, md)
        with open(path, "r+b") as f:
            f.truncate(os.path.getsize(path) - 4)
        try:
            read_safetensors(path)
            raise AssertionError("a truncated file read without error")
        except DvsError as e:
            _assert("do not fit" in str(e) or "trailing" in str(e), str(e))
    return "wrong shape, missing, unexpected, metadata, format, classes, dtype, truncation"


def _regenerate_test(folder):
    with tempfile.TemporaryDirectory(prefix="dvs-selftest-") as tmp:
        _run_cli(["fixtures", "--out", tmp])
        for name in sorted(os.listdir(tmp)):
            with open(os.path.join(tmp, name), "rb") as a, open(os.path.join(folder, name), "rb") as b:
                _assert(a.read() == b.read(), f"{name} differs from a fresh regeneration")
    return "identical"


def _run_cli(argv):
    """Runs a subcommand in-process with its progress lines swallowed."""
    args = make_parser().parse_args(argv)
    with contextlib.redirect_stdout(io.StringIO()):
        return args.func(args)


# ----------------------------------------------------------------------------------------------

def make_parser():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(required=True, dest="command")

    s = sub.add_parser("fixtures", help="write the fixture files the C++ tests read")
    s.add_argument("--out", default="tests/data/fixtures")
    s.set_defaults(func=cmd_fixtures)

    s = sub.add_parser("to-dvs", help="PyTorch state_dict (.pt) -> dvs checkpoint")
    s.add_argument("state_dict")
    s.add_argument("out")
    s.add_argument("--model-type", required=True, choices=["MS1_DVS", "MS3_DVS", "MSK_DVS", "VoxNet"])
    s.add_argument("--classes", required=True, type=int)
    s.add_argument("--class-names", help='comma-separated, or a JSON array: "ground,building,..."')
    s.add_argument("--voxel-sizes", help="metres, one per scale: 0.05,0.1,0.15")
    s.add_argument("--scales", type=int, help="K for MSK_DVS (default: number of voxel sizes)")
    s.add_argument("--grid", type=int, help="grid side (default 32)")
    s.add_argument("--channels", help="extractor channels (default 32,32,64,64; VoxNet: 32)")
    s.add_argument("--fc", type=int, help="extractor FC width (default 1024; VoxNet hidden: 128)")
    s.add_argument("--se-reduction", type=int, help="SE reduction r (default 16)")
    s.set_defaults(func=cmd_to_dvs)

    s = sub.add_parser("from-dvs", help="dvs checkpoint -> PyTorch state_dict (.pt)")
    s.add_argument("checkpoint")
    s.add_argument("out")
    s.set_defaults(func=cmd_from_dvs)

    s = sub.add_parser("check-forward", help="compare `dvs forward`'s logits with PyTorch on a full-size network")
    s.add_argument("--dvs", required=True, help="the dvs program (build/cli/dvs)")
    s.add_argument("--model", choices=["ms3", "ms1", "voxnet"], default="ms3")
    s.add_argument("--classes", type=int, default=9)
    s.add_argument("--batch", type=int, default=4)
    s.add_argument("--seed", type=int, default=1)
    s.add_argument("--tolerance", type=float, default=1e-4)
    s.add_argument("--threads", type=int, default=1)
    s.add_argument("--timeout", type=float, default=600)
    s.add_argument("--keep", help="folder to keep model.safetensors, grids.npy and logits.npy in")
    s.set_defaults(func=cmd_check_forward)

    s = sub.add_parser("time", help="PyTorch samples/s of full-size inference and training steps")
    s.add_argument("--models", default="ms1,ms3")
    s.add_argument("--classes", type=int, default=9)
    s.add_argument("--batch", type=int, default=16)
    s.add_argument("--iters", type=int, default=3)
    s.add_argument("--threads", type=int, default=2)
    s.set_defaults(func=cmd_time)

    s = sub.add_parser("selftest", help="replay every fixture and round-trip checkpoints")
    s.add_argument("--fixtures", default="tests/data/fixtures")
    s.set_defaults(func=cmd_selftest)
    return p


def main(argv=None):
    args = make_parser().parse_args(argv)
    try:
        return args.func(args) or 0
    except DvsError as e:
        print(f"{args.command}: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
