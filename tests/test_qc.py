import numpy as np

from walkswap.qc import contact_sheet, matte_image, overlay_frame, plot_params


def test_overlay_draws_outlines_and_joints():
    plate = np.full((120, 160, 3), 0.18, np.float32)
    matte = np.zeros((120, 160), bool)
    matte[30:90, 40:60] = True
    model = np.zeros((120, 160), bool)
    model[30:90, 100:120] = True
    img = overlay_frame(plate, matte=matte, model=model,
                        joints2d={"hip_l": [70.0, 60.0], "knee_l": [70.0, 90.0]})
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    grey = img[5, 150]
    # the matte outline is green, the model's red, inside stays the plate
    assert img[60, 40, 1] > 200 and img[60, 40, 0] < 150
    assert img[60, 100, 0] > 200 and img[60, 100, 1] < 120
    assert np.array_equal(img[60, 50], grey)
    # the bone between two left joints is drawn in the left colour (orange)
    r, g, b = img[75, 70]
    assert r > 200 and 100 < g < 220 and b < 100


def test_plot_and_sheet_shapes():
    frames = np.arange(1001, 1051)
    params = np.stack([np.sin(frames / 5.0 + k) for k in range(9)], axis=1)
    params[10] = np.nan
    img = plot_params(frames, params, names=[f"p{k}" for k in range(9)], width=600,
                      row_height=60, title="t")
    assert img.shape[1] == 600 and img.shape[0] > 9 * 60
    # curves are drawn: red pixels exist
    assert np.any((img[..., 0] > 150) & (img[..., 1] < 80))
    sheet = contact_sheet([[img, matte_image(np.eye(20, dtype=bool))]], labels=["a", "b"],
                          tile_width=100)
    assert sheet.shape[1] == 2 * 106 + 6
