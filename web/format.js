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

// The server's plain-ASCII words (classifier reasons, calibration reasons and summaries) in the
// page's notation: ±, τ, ν, χ², R², Δ, ln F; the numbers are left as they are.
const NOTATION = [
  [/ \+- /g, " ± "], [/\btau_(xx|yy|zz|xy)\b/g, "τ_$1"], [/\bd nu\//g, "dν/"], [/\bnu\b/g, "ν"],
  [/\bchi2\b/g, "χ²"], [/\bR\^2\b/g, "R²"], [/\bdelta (Q?AICc)\b/g, "Δ$1"], [/\bmu\b/g, "μ"],
  [/\bln_contact_force\b/g, "ln F (mean contact force)"], [/\bln_shear_rate\b/g, "ln γ̇"],
  [/\bln_stress\b/g, "ln τ"], [/\bln_inertial_number\b/g, "ln I"], [/\bgamma_dot\b/g, "γ̇"],
];
export function prettyText(text) {
  if (typeof text !== "string") return text;
  return NOTATION.reduce((t, [re, to]) => t.replace(re, to), text);
}
