/* BBC micro:bit (nRF51822, Cortex-M0), as QEMU's microbit models it: 256 KiB of flash at 0,
   16 KiB of RAM at 0x20000000 — the class of part the act-only Cortex-M0+ check is sized for. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 256K
  RAM   : ORIGIN = 0x20000000, LENGTH = 16K
}
