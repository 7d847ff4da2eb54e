// Number formatting shared by the plot, the detail panel and the lists.

const SUP = { "-": "⁻", 0: "⁰", 1: "¹", 2: "²", 3: "³", 4: "⁴", 5: "⁵", 6: "⁶", 7: "⁷", 8: "⁸", 9: "⁹" };

// 10000 -> "10⁴"; 3162.28 -> "3.16×10³": the way k* and t* are written in the literature.
export function sci(v, digits = 3) {
  if (v === null || v === undefined || !Number.isFinite(v)) return "—";
  if (v === 0) return "0";
  const e = Math.floor(Math.log10(Math.abs(v)) + 1e-9);
  const m = v / 10 ** e;
  const exp = String(e).split("").map((c) => SUP[c]).join("");
  if (Math.abs(m - Math.round(m)) < 1e-6 && Math.round(Math.abs(m)) === 1) return `${m < 0 ? "−" : ""}10${exp}`;
  if (e >= -2 && e <= 3) return num(v, digits);
  return `${num(m, digits)}×10${exp}`;
}

export const finite = (v) => typeof v === "number" && Number.isFinite(v);

// Significant digits, with a true minus sign.
export function num(v, digits = 3) {
  if (v === null || v === undefined || !Number.isFinite(v)) return "—";
  return Number(v.toPrecision(digits)).toString().replace("-", "−");
}

export function plusMinus(v, se, digits = 3) {
  if (v === null || v === undefined || !Number.isFinite(v)) return "—";
  return `${num(v, digits)} ± ${se === null || se === undefined ? "—" : num(se, 2)}`;
}
