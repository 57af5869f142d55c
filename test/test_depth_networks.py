"""Networks: torchvision/Monodepth2 parameter layout, Monodepth2 folder import, our checkpoint format."""
from __future__ import annotations

import torch
import pytest

from mono3d_ros.depth.checkpoint import DepthCheckpoint, load_checkpoint, save_checkpoint
from mono3d_ros.depth.model import DepthNet, PoseNet, architecture
from mono3d_ros.depth.monodepth2 import load_monodepth2
from mono3d_ros.errors import UserError

BN = ("weight", "bias", "running_mean", "running_var", "num_batches_tracked")


def bn(prefix: str, c: int) -> dict[str, tuple[int, ...]]:
    return {f"{prefix}.{k}": (() if k == "num_batches_tracked" else (c,)) for k in BN}


def torchvision_resnet18_keys(in_ch: int = 3) -> dict[str, tuple[int, ...]]:
    """torchvision resnet18 state-dict names and shapes, written out from the published layout."""
    keys = {"conv1.weight": (64, in_ch, 7, 7), **bn("bn1", 64)}
    in_c = 64
    for layer, c in zip((1, 2, 3, 4), (64, 128, 256, 512)):
        for block in (0, 1):
            p = f"layer{layer}.{block}"
            keys[f"{p}.conv1.weight"] = (c, in_c if block == 0 else c, 3, 3)
            keys |= bn(f"{p}.bn1", c)
            keys[f"{p}.conv2.weight"] = (c, c, 3, 3)
            keys |= bn(f"{p}.bn2", c)
            if block == 0 and layer > 1:
                keys[f"{p}.downsample.0.weight"] = (c, in_c, 1, 1)
                keys |= bn(f"{p}.downsample.1", c)
        in_c = c
    keys |= {"fc.weight": (1000, 512), "fc.bias": (1000,)}
    return keys


# Monodepth2 depth.pth for ResNet-18 (num_ch_enc 64,64,128,256,512; num_ch_dec 16,32,64,128,256)
DEPTH_PTH = {
    0: (256, 512), 1: (256, 512), 2: (128, 256), 3: (128, 256), 4: (64, 128), 5: (64, 128),
    6: (32, 64), 7: (32, 96), 8: (16, 32), 9: (16, 16),
}
DISPCONV = {10: 16, 11: 32, 12: 64, 13: 128}
POSE_PTH = {"net.0": (256, 512, 1, 1), "net.1": (256, 256, 3, 3), "net.2": (256, 256, 3, 3), "net.3": (12, 256, 1, 1)}


def random_state(shapes: dict[str, tuple[int, ...]], gen: torch.Generator) -> dict[str, torch.Tensor]:
    out = {}
    for k, s in shapes.items():
        if k.endswith("num_batches_tracked"):
            out[k] = torch.tensor(7)
        elif k.endswith("running_var"):
            out[k] = torch.rand(s, generator=gen) + 0.5
        else:
            out[k] = torch.randn(s, generator=gen) * 0.05
    return out


def write_monodepth2_folder(folder, with_pose=True):
    gen = torch.Generator().manual_seed(0)
    enc = {f"encoder.{k}": v for k, v in random_state(torchvision_resnet18_keys(), gen).items()}
    enc |= {"height": 192, "width": 640, "use_stereo": False}
    depth_shapes = {}
    for i, (o, c) in DEPTH_PTH.items():
        depth_shapes |= {f"decoder.{i}.conv.conv.weight": (o, c, 3, 3), f"decoder.{i}.conv.conv.bias": (o,)}
    for i, c in DISPCONV.items():
        depth_shapes |= {f"decoder.{i}.conv.weight": (1, c, 3, 3), f"decoder.{i}.conv.bias": (1,)}
    torch.save(enc, folder / "encoder.pth")
    torch.save(random_state(depth_shapes, gen), folder / "depth.pth")
    if with_pose:
        penc = {f"encoder.{k}": v for k, v in random_state(torchvision_resnet18_keys(6), gen).items()}
        pose_shapes = {}
        for k, s in POSE_PTH.items():
            pose_shapes |= {f"{k}.weight": s, f"{k}.bias": (s[0],)}
        torch.save(penc, folder / "pose_encoder.pth")
        torch.save(random_state(pose_shapes, gen), folder / "pose.pth")
    return enc


def test_resnet18_and_50_names_match_torchvision():
    net = DepthNet(architecture("resnet18", "disparity"))
    expected = {k: s for k, s in torchvision_resnet18_keys().items() if not k.startswith("fc.")}
    got = {k[len("encoder."):]: tuple(v.shape) for k, v in net.encoder.state_dict().items()}
    assert got == expected
    r50 = DepthNet(architecture("resnet50", "metric")).encoder.state_dict()
    assert r50["encoder.layer1.0.conv3.weight"].shape == (256, 64, 1, 1)
    assert r50["encoder.layer3.5.bn3.weight"].shape == (1024,)
    assert r50["encoder.layer4.0.downsample.0.weight"].shape == (2048, 1024, 1, 1)
    assert len({k.split(".")[2] for k in r50 if k.startswith("encoder.layer3.")}) == 6


def test_import_monodepth2_folder_predicts(tmp_path):
    enc = write_monodepth2_folder(tmp_path)
    ckpt = load_monodepth2(tmp_path)
    assert ckpt.input_size == (640, 192) and ckpt.source_focal_px == pytest.approx(0.58 * 640)
    assert ckpt.arch.num_layers == 18 and ckpt.arch.decoder_channels == (16, 32, 64, 128, 256)
    net = ckpt.build_depth().eval()
    assert torch.equal(net.encoder.state_dict()["encoder.layer3.0.conv1.weight"], enc["encoder.layer3.0.conv1.weight"])
    with torch.no_grad():
        depth = net.predict(torch.rand(1, 3, 64, 96))
    assert depth.shape == (1, 1, 64, 96) and (depth >= 0.1 - 1e-5).all() and (depth <= 100 + 1e-3).all()
    T = ckpt.build_pose()(torch.rand(1, 3, 64, 96), torch.rand(1, 3, 64, 96))
    assert T.shape == (1, 4, 4) and torch.allclose(T[:, 3], torch.tensor([[0.0, 0, 0, 1]]))


def test_import_rejects_wrong_files(tmp_path):
    with pytest.raises(UserError, match="not found"):
        load_monodepth2(tmp_path)
    write_monodepth2_folder(tmp_path, with_pose=False)
    sd = torch.load(tmp_path / "depth.pth")
    sd["decoder.3.conv.conv.weight"] = torch.zeros(128, 200, 3, 3)
    torch.save(sd, tmp_path / "depth.pth")
    with pytest.raises(UserError, match="do not fit"):
        load_monodepth2(tmp_path)
    (tmp_path / "depth.pth").write_bytes(b"garbage, not a zip")
    with pytest.raises(UserError, match="not a readable torch file"):
        load_monodepth2(tmp_path)


def test_own_checkpoint_roundtrip_and_errors(tmp_path):
    arch = architecture("lite", "metric", max_depth=80.0)
    net, pose = DepthNet(arch), PoseNet(arch)
    ckpt = DepthCheckpoint.from_models(net, pose, input_size=(320, 96), source_focal_px=181.0,
                                       source_camera_height_m=1.65, training_command="mono3d train depth ...")
    save_checkpoint(ckpt, tmp_path / "m.pt")
    back = load_checkpoint(tmp_path / "m.pt")
    assert back.arch == arch and back.input_size == (320, 96) and back.source_focal_px == 181.0
    x = torch.rand(1, 3, 96, 320)
    with torch.no_grad():
        assert torch.equal(back.build_depth().eval().predict(x), net.eval().predict(x))
    save_checkpoint(ckpt, tmp_path / "half.pt", half=True)
    assert (tmp_path / "half.pt").stat().st_size < 2.5e6
    with torch.no_grad():
        assert torch.allclose(load_checkpoint(tmp_path / "half.pt").build_depth().eval().predict(x),
                              net.predict(x), rtol=0.02)
    torch.save({"hello": 1}, tmp_path / "other.pt")
    with pytest.raises(UserError, match="not a mono3d_ros depth checkpoint"):
        load_checkpoint(tmp_path / "other.pt")
    (tmp_path / "cut.pt").write_bytes((tmp_path / "m.pt").read_bytes()[:1000])
    with pytest.raises(UserError, match="not a readable torch file"):
        load_checkpoint(tmp_path / "cut.pt")
    with pytest.raises(UserError, match="not found"):
        load_checkpoint(tmp_path / "none.pt")


@pytest.mark.parametrize("name,head,pose", [("depth_sup_lite.pt", "metric", False),
                                             ("depth_sup_lite_aug.pt", "metric", False),
                                             ("depth_selfsup_lite.pt", "disparity", True)])
def test_shipped_weights_load_with_their_metadata(name, head, pose):
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "mono3d_ros" / "weights" / name
    ckpt = load_checkpoint(path)
    assert path.stat().st_size < 2.5e6
    assert ckpt.arch.head == head and ckpt.has_pose == pose and ckpt.input_size == (320, 96)
    assert ckpt.source_focal_px == pytest.approx(720 * 320 / 1242, rel=1e-3) and ckpt.source_camera_height_m == 1.65
    assert ckpt.training_command.startswith(f"mono3d train depth --mode {'supervised' if not pose else 'selfsupervised'}")
