"""The message <-> array conversions refuse what breaks their contract."""

import numpy as np
import pytest
from myoe_msgs.msg import Action, NamedTensor

from myoe_agent import tensor_conversions
from myoe_robot_interface import conversions


@pytest.mark.parametrize("dtype", ["float32", "uint8", "bool", "int64", "float16"])
def test_tensor_round_trip(dtype):
    array = (np.arange(24).reshape(2, 3, 4) % 2).astype(dtype)
    back = tensor_conversions.tensor_to_array(tensor_conversions.array_to_tensor("x", array))
    assert back.dtype == array.dtype and back.shape == array.shape
    np.testing.assert_array_equal(back, array)


def test_tensor_with_wrong_byte_count_is_refused():
    msg = tensor_conversions.array_to_tensor("x", np.zeros((2, 3), np.float32))
    msg.shape = [2, 4]
    with pytest.raises(conversions.ConversionError, match="bytes for shape"):
        tensor_conversions.tensor_to_array(msg)


def test_tensor_with_object_dtype_is_refused():
    msg = NamedTensor(name="x", dtype="object", shape=[1], data=b"\x00" * 8)
    with pytest.raises(conversions.ConversionError, match="not allowed"):
        tensor_conversions.tensor_to_array(msg)


def test_duplicated_tensor_names_are_refused():
    t = tensor_conversions.array_to_tensor("x", np.zeros(2, np.float32))
    with pytest.raises(conversions.ConversionError, match="twice"):
        tensor_conversions.tensors_to_arrays([t, t])


def test_action_checks_size_and_finiteness():
    good = Action(values=[0.1, -0.2, 0.3, 0.0])
    np.testing.assert_allclose(conversions.action_to_array(good, 4), [0.1, -0.2, 0.3, 0.0],
                               rtol=1e-6)
    with pytest.raises(conversions.ConversionError, match="takes 4"):
        conversions.action_to_array(Action(values=[0.1, 0.2]), 4)
    with pytest.raises(conversions.ConversionError, match="non-finite"):
        conversions.action_to_array(Action(values=[0.1, float("nan"), 0.0, 0.0]), 4)


def test_bgr_image_is_converted_to_rgb():
    image = np.zeros((2, 2, 3), np.uint8)
    image[..., 0] = 255  # red in rgb
    msg = conversions.array_to_image(image)
    msg.encoding = "bgr8"
    assert conversions.image_to_array(msg)[0, 0].tolist() == [0, 0, 255]
