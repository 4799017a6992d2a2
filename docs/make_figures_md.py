"""Regenerate docs/figures.md from docs/figures/summary.json (run after `railvib figures --out docs/figures`)."""
import json
d=json.load(open('docs/figures/summary.json'))
def row(fig):
    return "\n".join(f"| {k} | {v['resonance_hz']:.1f} | {v['peak_db']:.1f} | {v['level_db_at_20hz']:.1f} | {v['level_db_at_100hz']:.1f} |" for k,v in d[fig].items())
hdr="| variant | resonance [Hz] | peak [dB re 1 µm] | at 20 Hz [dB] | at 100 Hz [dB] |\n|---|---|---|---|---|\n"
def diff(fig,a,b,key): return d[fig][a][key]-d[fig][b][key]
seed = {
 "fig6": "Pads 500 / 60 / 20 MN/m on normal ballast (60 MN/m², 60 kN s/m²). Seed: the curves are those of a mass-spring-damper, resonance between 30 and 80 Hz; a softer pad moves the resonance down and lowers the level, except around the new resonance, where it rises; the reduction is striking around the old resonance.",
 "fig7": "The same pads on soft ballast (30 MN/m², 30 kN s/m²). Seed: as Fig. 6, at lower frequencies.",
 "fig8": "The same pads on stiff ballast (120 MN/m², 120 kN s/m²). Seed: softer pads reduce the level more when the ballast is stiff.",
 "fig9": "Ballast 120/120, 60/60, 30/30 (pads 500 MN/m). Seed: softer ballast moves the resonance down; for fs > 60 Hz the reduction potential is some 20 dB (resonance shift), for fs < 30 Hz only about 3 dB (reduced receptance variation).",
 "fig10": "Ballast damping 60 vs 120 kN s/m². Seed: only increasing ballast damping reduces the level around the resonance, but it increases it slightly above.",
 "fig11": "Sleeper spacing 0.65 vs 0.5 m. Seed: shorter spacing lowers the level at all speeds and frequencies (but raises fs at a given speed).",
 "fig12": "UIC 50 vs UIC 60 rail (60 kg/m, I = 22.5e-6 m⁴). Seed: the heavier, stiffer rail lowers the level at all speeds.",
 "fig13": "P = 100 kN on 60/60 ballast vs P = 25 kN on light-traffic ballast 15/15. Seed: parametric excitation increases dramatically with train weight.",
}
P5,P6,P2='pad 500 MN/m','pad 60 MN/m','pad 20 MN/m'
res9=' / '.join('%.0f' % v['resonance_hz'] for v in d['fig9'].values())
ours = {
 "fig6": f"Resonance falls {d['fig6'][P5]['resonance_hz']:.0f} → {d['fig6'][P6]['resonance_hz']:.0f} → {d['fig6'][P2]['resonance_hz']:.0f} Hz; the peak rises ({d['fig6'][P5]['peak_db']:.1f} → {d['fig6'][P6]['peak_db']:.1f} → {d['fig6'][P2]['peak_db']:.1f} dB) while the level at 100 Hz falls by {diff('fig6',P5,P6,'level_db_at_100hz'):.1f} and {diff('fig6',P5,P2,'level_db_at_100hz'):.1f} dB; at 20 Hz the softer pads are {diff('fig6',P5,P6,'level_db_at_20hz'):.1f} and {diff('fig6',P5,P2,'level_db_at_20hz'):.1f} dB lower.",
 "fig7": f"Resonances {d['fig7'][P5]['resonance_hz']:.0f} / {d['fig7'][P6]['resonance_hz']:.0f} / {d['fig7'][P2]['resonance_hz']:.0f} Hz, the same ordering as Fig. 6.",
 "fig8": f"Resonances {d['fig8'][P5]['resonance_hz']:.0f} / {d['fig8'][P6]['resonance_hz']:.0f} / {d['fig8'][P2]['resonance_hz']:.0f} Hz; the 500 → 20 MN/m reduction at 100 Hz is {diff('fig8',P5,P2,'level_db_at_100hz'):.1f} dB here against {diff('fig7',P5,P2,'level_db_at_100hz'):.1f} dB on soft ballast (Fig. 7): larger on stiff ballast, as the seed says.",
 "fig9": f"Resonances {res9} Hz. At 100 Hz, 120/120 → 30/30 ballast gives {diff('fig9','ballast 120 MN/m^2, 120 kN s/m^2','ballast 30 MN/m^2, 30 kN s/m^2','level_db_at_100hz'):.1f} dB; at 20 Hz only {diff('fig9','ballast 120 MN/m^2, 120 kN s/m^2','ballast 30 MN/m^2, 30 kN s/m^2','level_db_at_20hz'):.1f} dB. Softer pads give {diff('fig6',P5,P2,'level_db_at_100hz'):.1f} dB at 100 Hz (Fig. 6) and {diff('fig8',P5,P2,'level_db_at_100hz'):.1f} dB on stiff ballast (Fig. 8), but only {diff('fig6',P5,P2,'level_db_at_20hz'):.1f} dB at 20 Hz: 'some 20 dB' above 60 Hz, about 3 dB below 30 Hz.",
 "fig10": f"The resonance stays at {d['fig10']['ballast damping 60 kN s/m^2']['resonance_hz']:.0f} Hz, the peak drops {diff('fig10','ballast damping 60 kN s/m^2','ballast damping 120 kN s/m^2','peak_db'):.1f} dB, and the level at 100 Hz rises {-diff('fig10','ballast damping 60 kN s/m^2','ballast damping 120 kN s/m^2','level_db_at_100hz'):.1f} dB.",
 "fig11": f"l = 0.5 m is {diff('fig11','l = 0.65 m','l = 0.5 m','level_db_at_20hz'):.1f} dB lower at 20 Hz, {diff('fig11','l = 0.65 m','l = 0.5 m','peak_db'):.1f} dB at the peak and {diff('fig11','l = 0.65 m','l = 0.5 m','level_db_at_100hz'):.1f} dB at 100 Hz (the bay variation a_1 falls with l).",
 "fig12": f"UIC 60 is {diff('fig12','UIC 50','UIC 60','level_db_at_20hz'):.1f} dB lower at 20 Hz, {diff('fig12','UIC 50','UIC 60','peak_db'):.1f} dB at the peak and {diff('fig12','UIC 50','UIC 60','level_db_at_100hz'):.1f} dB at 100 Hz.",
 "fig13": f"The light train on soft ballast peaks at {d['fig13']['P = 25 kN, ballast 15/15']['resonance_hz']:.0f} Hz, {diff('fig13','P = 100 kN, ballast 60/60','P = 25 kN, ballast 15/15','peak_db'):.1f} dB below the heavy one (the load alone accounts for 12 dB).",
}
titles={6:"pad stiffness, normal ballast",7:"pad stiffness, soft ballast",8:"pad stiffness, stiff ballast",9:"ballast stiffness and damping",10:"ballast damping",11:"sleeper spacing",12:"rail section",13:"train weight"}
a0,a1=d['fig4']['a0_m_per_N'],d['fig4']['a1_m_per_N']
parts=[f"""# The seed's figures, reproduced

Made by `railvib figures --out docs/figures` (or `python -m railvib_jax.figures`): a PNG and a
CSV per figure and `summary.json` with the numbers quoted here. The seed's axes did not
survive its OCR, so each figure states its own: displacement levels are **dB re 1 µm** of
the peak displacement amplitude (`2|x_1|` for the parametric response), frequencies in Hz.
Vehicle: a rigid 600 kg wheel under 100 kN (25 kN in Fig. 13's light case), rigid contact;
track: Table 1 unless stated. All numbers come from the model; nothing is tuned to the paper.

## Fig. 4: receptance variation through a bay (static, pads 500 MN/m)

![fig 4](figures/fig04.png)

Seed: `a_1(0) ≈ -82.5e-12 m/N`, about 2 % of the average `a_0(0)`; `G_0(x|x) ≈ a_0 + 2 a_1 cos k_1 x`.
Ours: `a_0(0) = {a0:.4e} m/N`, `a_1(0) = {a1:.4e} m/N`; the receptance varies by
{d['fig4']['variation_percent']:.2f} % peak to peak (`2|a_1|/a_0` = {200*abs(a1)/a0:.2f} %), and the two-term Fourier
series (dashed) is indistinguishable from it.

## Fig. 5: roughness against parametric excitation (λ0 = l = 0.65 m, r0 = 16.5 µm)

![fig 5](figures/fig05.png)

Seed: rail and wheel vibrations are equal around the ballast resonance, 60 Hz; below it the rail
moves less than the wheel, above it more; the wheel's response equals the parametric one.
Ours: rail = wheel at {d['fig5']['rail_equals_wheel_hz']:.1f} Hz; below it the rail is below the wheel at every
frequency; the wheel's roughness response and the full parametric `2|x_1|` differ by at most
{100*d['fig5']['max_relative_difference_wheel_vs_parametric']:.2f} % (the identity with the three-term form, eq. 17, is exact and tested).
"""]
for n in range(6,14):
    f=f"fig{n}"
    parts.append(f"## Fig. {n}: {titles[n]}\n\n![fig {n}](figures/fig{n:02d}.png)\n\n{seed[f]}\n\nOurs: {ours[f]}\n\n{hdr}{row(f)}\n")
v=d['velocity']
parts.append("## Velocity dependence: how far from the low-velocity limit?\n\n![velocity](figures/velocity.png)\n\n"
"The default solver uses the seed's low-velocity coefficients `a_n(ω)` (eq. 7). "
"`parametric_response(..., low_velocity=False)` uses the velocity-dependent moving-point coefficients "
"(eq. 6; docs/theory.md T12). For Table 1 and the 600 kg / 100 kN wheel, the ratio of the two `2|x_1|` is:\n\n"
"| speed | " + " | ".join(v.keys()) + " |\n|---|" + "---|"*len(v) + "\n| velocity-dependent / low-velocity [dB] | " + " | ".join(f"{x:+.2f}" for x in v.values()) + " |\n\n"
"So the low-velocity limit holds to better than 0.6 dB up to 500 km/h for the amplitude. The phase is "
"another matter: the deflection bowl lags the moving load (first order in v); the independent "
"time-domain check (tests/test_timedomain.py) sees a 2 % (15 m/s) and 4 % (30 m/s) complex difference "
"with the low-velocity coefficients and 3e-5 / 2e-4 with the velocity-dependent ones. Part of the "
"ratio at low speed (about 0.1 %) is an artefact of hysteretic damping, which is discontinuous at ω = 0: "
"a moving static load always sees ω = vκ ≠ 0 (docs/theory.md).\n")
open('docs/figures.md','w').write("\n".join(parts))
