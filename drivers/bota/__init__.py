"""Bota Systems gen0 serial F/T sensors: ``codec`` (frames, CRC-16/X-25, set-up commands), ``driver``
(``BotaSerialSensor`` over pyserial), ``emulator`` (``BotaEmulator`` on a pty pair) and ``family``
(``BotaFamily``, the entry point ``bota_serial``)."""

from drivers.bota.family import BotaFamily

__all__ = ["BotaFamily"]
