import json

import numpy as np
import pytest

from radarflow.schemas.datasets import FMCW, UWB, SchemaError, build_fmcw, build_uwb, validate


def test_builders_are_valid():
    validate(build_fmcw())
    validate(build_uwb())
    validate(build_fmcw(radars=("a", "b", "c"), n_tx_config=6, model="ti-awr2243boost"))


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda ds: ds.drop_vars("captured"), "missing variable 'captured'"),
        (lambda ds: ds.drop_vars("tx_weights"), "missing variable 'tx_weights'"),
        (lambda ds: ds.assign(iq=ds.iq.astype("complex128")), "expected complex64"),
        (lambda ds: ds.assign(captured=ds.captured.astype("f4")), "variable 'captured' has dtype float32"),
        (lambda ds: ds.assign(pose_yaw_deg=ds.pose_yaw_deg.transpose()), None),
        (lambda ds: _drop_attr(ds, "slope_hz_per_s", "units"), "lacks attr 'units'"),
        (lambda ds: _set_attr(ds, "slope_hz_per_s", "units", "MHz/us"), "has units 'MHz/us'"),
        (lambda ds: _drop_global(ds, "truth"), "missing attr 'truth'"),
        (lambda ds: _set_global(ds, "truth", "{not json"), "'truth' is not a JSON string"),
        (lambda ds: _set_global(ds, "schema", "radarflow.uwb"), None),
        (lambda ds: ds.assign(slope_hz_per_s=ds.slope_hz_per_s * np.nan), "non-finite"),
        (lambda ds: ds.assign(iq=ds.iq.where(ds.iq.real > 10, np.nan + 0j)), "non-finite sample"),
        (lambda ds: ds.expand_dims(extra=2), "unexpected dims"),
    ],
)
def test_each_rule_has_a_failing_example(mutate, message):
    ds = mutate(build_fmcw())
    with pytest.raises(SchemaError) as info:
        validate(ds, FMCW)
    if message:
        assert any(message in e for e in info.value.errors), info.value.errors


def test_all_violations_collected():
    ds = build_uwb().drop_vars(["captured", "fps_hz"])
    ds.attrs.pop("kind")
    with pytest.raises(SchemaError) as info:
        validate(ds, UWB)
    assert len(info.value.errors) == 3
    assert "3 schema violation(s)" in str(info.value)


def test_nan_allowed_in_invalid_frames():
    ds = build_uwb(n_slow_time=6)
    iq = ds.iq.values.copy()
    iq[..., 2, :] = np.nan
    fv = ds.frame_valid.values.copy()
    fv[..., 2] = False
    validate(ds.assign(iq=(ds.iq.dims, iq), frame_valid=(ds.frame_valid.dims, fv)).pipe(_restamp))


def test_unknown_schema_name():
    ds = build_fmcw()
    ds.attrs["schema"] = "nope"
    with pytest.raises(SchemaError, match="expected one of"):
        validate(ds)


def _restamp(ds):
    from radarflow.schemas.datasets import stamp_attrs

    return stamp_attrs(ds, UWB if ds.attrs["schema"] == UWB.name else FMCW)


def _drop_attr(ds, var, attr):
    ds = ds.copy()
    ds[var].attrs.pop(attr)
    return ds


def _set_attr(ds, var, attr, value):
    ds = ds.copy()
    ds[var].attrs[attr] = value
    return ds


def _drop_global(ds, attr):
    ds = ds.copy()
    ds.attrs.pop(attr)
    return ds


def _set_global(ds, attr, value):
    ds = ds.copy()
    ds.attrs[attr] = value
    return ds


def test_truth_round_trips_as_json():
    ds = build_fmcw()
    assert json.loads(ds.attrs["truth"]) == []
