"""Built-in block detectors: ``yolo_obb`` and ``oracle`` (``bt_assembly.vision``)."""

from bt_assembly import hookimpl
from bt_assembly.vision.oracle import OracleDetector
from bt_assembly.vision.yolo import YoloObbDetector


@hookimpl
def bt_assembly_register_block_detectors(register):
    register("yolo_obb", YoloObbDetector)
    register("oracle", OracleDetector)
