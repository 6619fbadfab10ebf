import smarod


def test_native_module_is_importable_and_computes():
    assert smarod.norm3(3.0, 4.0, 12.0) == 13.0
    assert smarod.__version__.count(".") == 2
