import numpy as np
import pytest
import torch
from PIL import Image

from pignav_sdk import InvalidInputError, PreprocessConfig
from pignav_sdk import preprocess as pp
from pignav_sdk.preprocess import MAX_IMAGE_SIDE, load_images, preprocess_images

CFG = PreprocessConfig()
S = 32


def prep(images, **kwargs):
    return preprocess_images(images, S, CFG, **kwargs)


def test_canonical_uint8_and_normalisation():
    img = np.full((S, S, 3), 255, np.uint8)
    x, batched = prep(img)
    assert x.shape == (1, 3, S, S) and x.dtype == torch.float32 and x.is_contiguous() and not batched
    expected = (1 - np.array(CFG.mean)) / np.array(CFG.std)
    np.testing.assert_allclose(x[0, :, 0, 0].numpy(), expected, rtol=1e-6)


def test_channel_order_is_rgb():
    img = np.zeros((S, S, 3), np.uint8)
    img[..., 0] = 255  # pure red
    x, _ = prep(img)
    assert x[0, 0].mean() > 2 and x[0, 1].mean() < -1 and x[0, 2].mean() < -1


def test_float_in_unit_range_matches_uint8(random_image):
    img = random_image(0, S, S)
    a, _ = prep(img)
    for dtype in (np.float16, np.float32, np.float64):
        b, _ = prep(img.astype(dtype) / 255)
        torch.testing.assert_close(b, a, rtol=0, atol=2e-3)
    c, _ = prep(random_image(0).astype(np.float32) / 255)  # resized: only rounding differs from uint8
    d, _ = prep(random_image(0))
    torch.testing.assert_close(c, d, rtol=0, atol=0.03)


def test_pil_images(random_image):
    img = random_image(0)
    ref, _ = prep(img)
    torch.testing.assert_close(prep(Image.fromarray(img))[0], ref, rtol=0, atol=0)
    # RGBA: the alpha channel is dropped (not composited), as Image.convert("RGB") does.
    rgba = np.dstack([img, np.full(img.shape[:2], 7, np.uint8)])
    torch.testing.assert_close(prep(Image.fromarray(rgba, "RGBA"))[0], ref, rtol=0, atol=0)
    # L (grayscale): replicated to three equal channels.
    gray = img[..., 0]
    as_l = prep(Image.fromarray(gray, "L"))[0]
    torch.testing.assert_close(as_l, prep(np.dstack([gray] * 3))[0], rtol=0, atol=0)


def test_torch_tensors(random_image):
    img = random_image(0)
    ref, _ = prep(img)
    chw = torch.from_numpy(img).permute(2, 0, 1)
    x, batched = prep(chw)
    assert not batched
    torch.testing.assert_close(x, ref, rtol=0, atol=0)
    x, _ = prep(chw.float() / 255)
    torch.testing.assert_close(x, ref, rtol=0, atol=0.03)
    x, _ = prep(chw.to(torch.bfloat16) / 255)
    torch.testing.assert_close(x, ref, rtol=0, atol=0.05)
    batch = torch.stack([chw, chw.flip(-1)])  # B x 3 x H x W
    x, batched = prep(batch)
    assert batched and x.shape == (2, 3, S, S)
    torch.testing.assert_close(x[:1], ref, rtol=0, atol=0)


def test_numpy_batch_and_list_of_different_sizes(random_image):
    a, b, c = random_image(0), random_image(1), random_image(2, 120, 90)
    x, batched = prep(np.stack([a, b]))
    assert batched and x.shape == (2, 3, S, S)
    y, batched = prep([a, c, Image.fromarray(b)])
    assert batched and y.shape == (3, 3, S, S)
    torch.testing.assert_close(y[0], x[0], rtol=0, atol=0)
    torch.testing.assert_close(y[1], prep(c)[0][0], rtol=0, atol=0)
    torch.testing.assert_close(y[2], x[1], rtol=0, atol=0)
    z, batched = prep((a,))
    assert batched and z.shape == (1, 3, S, S)


def test_non_contiguous_inputs(random_image):
    big = random_image(0, 96, 128)
    crop = big[10:70, 20:110]
    assert not crop.flags.c_contiguous
    torch.testing.assert_close(prep(crop)[0], prep(crop.copy())[0], rtol=0, atol=0)
    strided = big[::2, ::2]
    torch.testing.assert_close(prep(strided)[0], prep(strided.copy())[0], rtol=0, atol=0)
    bgr_view = big[:, :, ::-1]  # what frame[:, :, ::-1] gives: a negative-stride view
    assert bgr_view.strides[-1] < 0
    torch.testing.assert_close(prep(bgr_view, color_order="bgr")[0], prep(big)[0], rtol=0, atol=0)
    torch.testing.assert_close(prep(bgr_view)[0], prep(np.ascontiguousarray(bgr_view))[0], rtol=0, atol=0)


def test_bgr_color_order(random_image):
    rgb = random_image(0)
    bgr = np.ascontiguousarray(rgb[..., ::-1])
    torch.testing.assert_close(prep(bgr, color_order="bgr")[0], prep(rgb)[0], rtol=0, atol=0)
    assert (prep(bgr)[0] - prep(rgb)[0]).abs().max() > 1  # the test would notice a missing swap
    batch = np.stack([bgr, bgr])
    torch.testing.assert_close(prep(batch, color_order="bgr")[0][1], prep(rgb)[0][0], rtol=0, atol=0)


def test_center_crop_keeps_the_middle_square():
    img = np.zeros((40, 80, 3), np.uint8)
    img[:, 20:60] = 200  # the centre 40 x 40 square is bright, the sides black
    x, _ = prep(img)
    torch.testing.assert_close(x, prep(np.full((40, 40, 3), 200, np.uint8))[0])
    stretched, _ = preprocess_images(img, S, PreprocessConfig(crop="none"))
    assert stretched[0, :, :, 0].mean() < x[0, :, :, 0].mean()  # the black sides are kept


def test_float_slightly_outside_unit_range_is_clipped():
    img = np.full((S, S, 3), 1.0005, np.float32)
    torch.testing.assert_close(prep(img)[0], prep(np.full((S, S, 3), 255, np.uint8))[0])


def test_max_side_is_accepted():
    x, _ = prep(np.zeros((MAX_IMAGE_SIDE, 2, 3), np.uint8))
    assert x.shape == (1, 3, S, S)


def test_too_large_is_refused_before_any_resize(monkeypatch):
    def no_resize(*args, **kwargs):
        raise AssertionError("cv2.resize called on an image that should have been refused")

    monkeypatch.setattr(pp.cv2, "resize", no_resize)
    for big in (
        np.zeros((MAX_IMAGE_SIDE + 1, 4, 3), np.uint8),
        torch.zeros(3, 4, MAX_IMAGE_SIDE + 1, dtype=torch.uint8),
        Image.new("RGB", (MAX_IMAGE_SIDE + 1, 2)),
    ):
        with pytest.raises(InvalidInputError, match=f"exceeds the {MAX_IMAGE_SIDE} px limit"):
            prep(big, name="obs")


REFUSED = [
    ("grayscale 2D", np.zeros((S, S), np.uint8), ["grayscale", "(32, 32)", "cv2.COLOR_GRAY2RGB"]),
    ("H x W x 1", np.zeros((S, S, 1), np.uint8), ["3 colour channels", "(32, 32, 1)", "GRAY2RGB"]),
    ("RGBA numpy", np.zeros((S, S, 4), np.uint8), ["3 colour channels", "(32, 32, 4)", "img[..., :3]"]),
    ("CHW numpy", np.zeros((3, S, S), np.uint8), ["(3, 32, 32)", "channel-last"]),
    ("B x 3 x H x W numpy", np.zeros((2, 3, S, S), np.uint8), ["(3, 32, 32)", "channel-last"]),
    ("rank 1", np.zeros(12, np.uint8), ["rank 1", "(12,)"]),
    ("rank 5", np.zeros((1, 1, S, S, 3), np.uint8), ["rank 5"]),
    ("rank 0", np.array(3, np.uint8), ["rank 0"]),
    ("empty image", np.zeros((0, S, 3), np.uint8), ["empty image"]),
    ("empty batch", np.zeros((0, S, S, 3), np.uint8), ["empty batch"]),
    ("empty list", [], ["empty list"]),
    ("NaN", np.full((S, S, 3), np.nan, np.float32), ["NaN or Inf"]),
    ("Inf", np.full((S, S, 3), np.inf, np.float64), ["NaN or Inf"]),
    ("0-255 floats", np.full((S, S, 3), 200.0, np.float32), ["must be in [0, 1]", "200", "astype(np.uint8)"]),
    ("negative floats", np.full((S, S, 3), -0.5, np.float32), ["must be in [0, 1]", "-0.5"]),
    ("uint16", np.zeros((S, S, 3), np.uint16), ["unsupported dtype uint16"]),
    ("int64", np.zeros((S, S, 3), np.int64), ["unsupported dtype int64"]),
    ("bool", np.zeros((S, S, 3), bool), ["unsupported dtype bool"]),
    ("torch H x W x 3", torch.zeros(S, S, 3), ["channel-first", "(32, 32, 3)"]),
    ("torch rank 2", torch.zeros(S, S), ["channel-first", "(32, 32)"]),
    ("torch int32", torch.zeros(3, S, S, dtype=torch.int32), ["unsupported dtype int32"]),
    ("string", "frame.png", ["got str"]),
    ("None", None, ["got NoneType"]),
    ("batch in a list", [np.zeros((2, S, S, 3), np.uint8)], ["[0]", "batch", "inside a list"]),
    ("bad list item", [np.zeros((S, S, 3), np.uint8), np.zeros((S, S), np.uint8)], ["[1]", "grayscale"]),
]


@pytest.mark.parametrize(("what", "bad", "words"), REFUSED, ids=[r[0] for r in REFUSED])
@pytest.mark.parametrize("arg", ["obs", "goal"])
def test_refusals_name_the_argument_and_what_was_received(policy, random_image, what, bad, words, arg):
    good = random_image(0)
    args = (bad, good) if arg == "obs" else (good, bad)
    with pytest.raises(InvalidInputError) as info:
        policy.step_batch(*args)
    msg = str(info.value)
    assert msg.startswith(arg), msg
    assert "Accepted: RGB uint8 numpy H x W x 3" in msg
    for word in words:
        assert word in msg, (word, msg)
    if arg == "obs":  # the single-image API refuses the same way
        with pytest.raises(InvalidInputError, match=r"^obs"):
            policy.step(*args)


def test_bad_color_order(policy, random_image):
    img = random_image(0)
    with pytest.raises(InvalidInputError, match="color_order must be 'rgb' or 'bgr'.*'BGR'"):
        policy.step(img, img, color_order="BGR")


def test_load_images_returns_rgb_arrays(random_image):
    img = random_image(0)
    arrays, batched = load_images(img[..., ::-1], color_order="bgr")
    assert not batched and len(arrays) == 1
    np.testing.assert_array_equal(arrays[0], img)
    arrays, batched = load_images(np.full((4, 5, 3), 0.5, np.float64))
    assert arrays[0].dtype == np.float32
