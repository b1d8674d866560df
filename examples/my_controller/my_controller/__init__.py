"""A controller of your own for robosmc: Slotine and Li's passivity-based law (``pbc.PassivityBased``)."""

from .pbc import PassivityBased

__all__ = ["PassivityBased"]
