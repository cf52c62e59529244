/* Arm MPS2 AN386 (Cortex-M4), as QEMU's mps2-an386 models it: 4 MiB ZBT SSRAM1 at 0 holds the
   code and the blobs (the "flash"), 4 MiB SSRAM2/3 at 0x20000000 the data. The figures a real
   part needs (text + rodata, data + bss + stack) are measured by scripts/firmware.sh. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
