# Used by insn-mix.sh: parses QEMU "-d in_asm,exec,nochain" (ARM), weights each translated block's
# instruction classes by its executions between the two executions of the block at MARK.
/^IN:/ { inblk = 1; pc = ""; next }
inblk && /^0x[0-9a-f]+:/ {
  a = $1; sub(":", "", a); a = tolower(a); if (pc == "") { pc = a; n[pc] = 0 }
  i = 2; while (i <= NF && $i ~ /^[0-9a-f][0-9a-f][0-9a-f][0-9a-f]$/) i++
  m = $i; sub(/\..*/, "", m)
  c = "alu"
  if (m ~ /^vdiv/) c = "vdiv"; else if (m ~ /^vsqrt/) c = "vsqrt";
  else if (m ~ /^(ldr|ldm|pop|vldr|vldm|vpop|ldrd)/) c = "load";
  else if (m ~ /^(str|stm|push|vstr|vstm|vpush|strd)/) c = "store";
  else if (m ~ /^(b|bl|blx|bx|cbz|cbnz|beq|bne|bcs|bcc|bmi|bpl|bvs|bvc|bhi|bls|bge|blt|bgt|ble|bhs|blo|tbb|tbh)$/) c = "branch";
  else if (m ~ /^(udiv|sdiv)$/) c = "idiv";
  else if (m ~ /^v/) c = "fp";
  n[pc]++; k[pc, c]++; cls[c] = 1; next
}
/^$/ { inblk = 0 }
/^Trace/ { split($0, f, "/"); p = "0x" tolower(f[2]); if (p == MARK) { on = !on; next } if (on) x[p]++ }
END {
  for (p in x) { tot += x[p] * n[p]; for (c in cls) s[c] += x[p] * k[p, c]; if (!(p in n)) miss += x[p] }
  printf "total_insn %d  tb_exec_without_block %d\n", tot, miss
  for (c in cls) printf "%s %d (%.2f%%)\n", c, s[c], 100 * s[c] / tot
  # Cortex-M4 timings (TRM): ALU/FP 1 cycle; load 1-2 (pipelined/not); store 1-2; branch 1+P with
  # P = 1..3 (taken; not taken 1); VDIV/VSQRT 14; SDIV/UDIV 2-12. Zero-wait-state fetch assumed.
  base = s["alu"] + s["fp"]; dv = 14 * (s["vdiv"] + s["vsqrt"])
  lo = base + s["load"] + s["store"] + 2 * s["branch"] + dv + 2 * s["idiv"]
  mid = base + 2 * s["load"] + s["store"] + 3 * s["branch"] + dv + 6 * s["idiv"]
  hi = base + 2 * s["load"] + 2 * s["store"] + 4 * s["branch"] + dv + 12 * s["idiv"]
  printf "cycles low/mid/high %.0f / %.0f / %.0f (CPI %.2f / %.2f / %.2f)\n", lo, mid, hi, lo / tot, mid / tot, hi / tot
  printf "at 168 MHz: %.0f / %.0f / %.0f ms\n", lo / 168e3, mid / 168e3, hi / 168e3
}
