"""The explorer's ipywidgets: sliders, panels, readouts, the two-joint map, the sweep player.

:class:`ExplorerUI` only lays out and wires widgets; what each panel shows comes from
:class:`bodyimage_lite.explorer.core.MotorExplorer`. One change of a slider makes one
:meth:`ExplorerUI.refresh`: one prediction, one render (the truth), a few small PNGs, then the
widget updates, the status line last (its update count lets a browser tell when a change is on
screen).

Every widget a test or a reader may look for carries a CSS class: ``bi-explorer`` (the whole),
``bi-joint-<name>`` and ``bi-threshold`` (sliders: one per joint of the model), ``bi-panel-<name>``
(images, names in :data:`PANELS`), ``bi-readout-<name>`` (readouts), ``bi-map``, ``bi-play``,
``bi-worst``, ``bi-status`` (its ``bi-update`` span's ``data-joints`` is the number of joint
sliders, so a browser can tell when all of them are on the page).
"""

from __future__ import annotations

import html
import time

import ipywidgets as W
import numpy as np

from bodyimage_lite.explorer import draw
from bodyimage_lite.explorer.memory import release_memory
from bodyimage_lite.explorer.views import (
    MAP_QUANTITIES,
    MIN_ARM_SHARE,
    UNDEFINED,
    VIEW_TITLES,
    parse_angle,
    sweep_values,
)
from bodyimage_lite.formatting import percent
from bodyimage_lite.masks import AGREEMENT

# The sweep player's state: ipywidgets 8 names the synced trait ``playing``, ipywidgets 7 (Colab's
# runtime) ``_playing``; the explorer reads and sets whichever this ipywidgets has.
PLAYING = "playing" if "playing" in W.Play.class_trait_names() else "_playing"

# name: title. The network's panels, then the truth's, then the posture.
PANELS = {
    "image": VIEW_TITLES["image"],
    "error": "predicted error ê (RGB mean)",
    "mask": VIEW_TITLES["mask"],
    "masked": VIEW_TITLES["masked"],
    "render": "true render (simulator)",
    "true_mask": "true mask",
    "agreement": "agreement of the masks",
    "posture": "the posture (forward kinematics; green: nearest training posture)",
}
TRUTH_PANELS = ("render", "true_mask", "agreement")
PIXELATED = ("image", "error", "mask", "masked", "true_mask", "agreement")
READOUTS = ("mask_match", "appearance_match", "body", "nearest", "truth_note", "worst", "map_note")
SLIDER_STYLE = {"description_width": "120px"}
PANEL_W, PANEL_H = 240, 180
# A cell's text: ipywidgets' button keeps its old text when given an empty description, so the
# unmarked cells hold a space.
MARK, NO_MARK = "●", " "
OUT_MARK = "×"  # a map cell where the arm is (almost) out of view
POSTURE_SIZE = 180  # each of the stick figure's three views, pixels

CSS = """
<style>
.bi-explorer { font-size: 13px; }
.bi-explorer .bi-pixelated { image-rendering: pixelated; }
.bi-explorer .bi-panel { object-fit: contain; background: #f4f4f4; outline: 1px solid #ddd; }
.bi-explorer .bi-title { font-size: 12px; text-align: center; color: #333; }
.bi-explorer .bi-section { font-weight: bold; font-size: 13px; margin: 6px 0 2px 0; }
.bi-explorer .bi-cell { padding: 0 !important; margin: 0 !important; min-width: 0 !important;
  font-size: 10px; line-height: 10px; border: 0; }
.bi-explorer .bi-swatch { display: inline-block; width: 12px; height: 12px; margin: 0 4px 0 10px;
  vertical-align: middle; border: 1px solid #666; }
.bi-explorer .bi-note { color: #8a4b00; }
</style>
"""


# Every colour in the page has its words (the agreement's come from masks.AGREEMENT, the error's from
# its colour bar, the map's from its legend).
MASK_LEGEND = (
    "mask ê ≤ T, one component (R, G, B) at a time:",
    [
        ("#ffffff", "all three are body"),
        ("#000000", "none is"),
        ("#ff0000", "only R is (likewise green, blue; yellow: R and G; cyan: G and B; magenta: R and B)"),
    ],
)
POSTURE_LEGEND = (
    "posture:",
    [
        (draw.ARM_COLOURS[0], "upper arm"),
        (draw.ARM_COLOURS[1], "forearm"),
        (draw.ARM_COLOURS[2], "hand"),
        (draw.BODY_COLOUR, "torso, head and left arm"),
        (draw.CAMERA_COLOUR, "camera and its line of sight"),
        (draw.GHOST_COLOUR, "the nearest training posture"),
    ],
)


def _legend(legend, css_class: str):
    title, items = legend
    swatches = "".join(
        f"<span class='bi-swatch' style='background:{c}'></span>{html.escape(words)}" for c, words in items
    )
    w = W.HTML(f"<div class='bi-legend'>{html.escape(title)}{swatches}</div>")
    w.add_class(css_class)
    return w


def _blank(h: int = 60, w: int = 80) -> np.ndarray:
    return np.full((h, w, 3), 235, np.uint8)


def _score(name: str, x: float | None) -> str:
    """A measure as a percentage, or "n/a" with the reason as its tooltip where it is undefined."""
    if x is None:
        return f"<span class='bi-value bi-na' title='{html.escape(UNDEFINED[name])}'>n/a</span>"
    return f"<span class='bi-value'>{percent(x)}</span>"


class ExplorerUI:
    """The widgets of one :class:`~bodyimage_lite.explorer.core.MotorExplorer`.

    ``threshold_slider``: show the T slider; ``map_steps``: cells per side of the two-joint map;
    ``sweep_steps``: postures of one Play sweep; ``map_joints``: the map's two joints at start (the
    model's first two when the model lacks one of them). Sliders, the map's and the sweep's joint
    choices are the model's joints (``explorer.arm``).
    """

    def __init__(
        self,
        explorer,
        threshold_slider: bool = True,
        map_steps: int = 13,
        sweep_steps: int = 21,
        map_joints=("RShoulderPitch", "RShoulderRoll"),
    ):
        self.W, self.ex = W, explorer
        arm = self.arm = explorer.arm
        if not set(map_joints) <= set(arm.joint_names):
            map_joints = arm.joint_names[:2]
        self.count = 0
        self._quiet = False  # True while the kernel moves sliders itself (no second refresh)
        self.map_steps, self.sweep_steps = int(map_steps), int(sweep_steps)
        self._marker = None
        self._marks: dict = {}  # (row on screen, column) -> the cell's own mark: " " or "×"

        # --- controls ---
        # Each joint: a slider, a box to type an angle in (refused, with the reason, when it is not a
        # number or outside the joint's range; a comma reads as a decimal point), the range, a message.
        self.sliders, self.entries, self.entry_errors, self.joint_rows = {}, {}, {}, {}
        for name, (lo, hi), value in zip(arm.joint_names, arm.joint_ranges, explorer.motor):
            s = W.FloatSlider(
                value=float(value),
                min=lo,
                max=hi,
                step=0.01,
                description=name,
                readout=False,
                continuous_update=True,
                style=SLIDER_STYLE,
                layout=W.Layout(width="330px"),
            )
            s.observe(self._on_joint, names="value")
            s.observe(lambda change, name=name: self._show_entry(name), names="value")
            entry = W.Text(
                value=f"{value:.2f}",
                continuous_update=False,
                tooltip=f"type an angle in radians and press Enter ({lo:.2f} to {hi:.2f})",
                layout=W.Layout(width="64px"),
            )
            entry.add_class("bi-entry")
            entry.observe(lambda change, name=name: self._on_entry(name, change), names="value")
            span = W.HTML(f"<span class='bi-range'>{lo:.2f} to {hi:.2f} rad</span>")
            error = W.HTML("")
            error.add_class("bi-entry-error")
            row = W.VBox([W.HBox([s, entry, span]), error])
            row.add_class("bi-joint").add_class(f"bi-joint-{name}")
            self.sliders[name], self.entries[name], self.entry_errors[name], self.joint_rows[name] = (
                s,
                entry,
                error,
                row,
            )
        self._entry_quiet = False  # True while the kernel writes an entry's text itself
        self.t_slider = W.FloatSlider(
            value=explorer.threshold,
            min=0.0,
            max=max(0.5, 2 * explorer.threshold),
            step=0.001,
            description="threshold T",
            readout_format=".3f",
            continuous_update=True,
            style=SLIDER_STYLE,
            layout=W.Layout(width="420px", display=None if threshold_slider else "none"),
        )
        self.t_slider.add_class("bi-threshold")
        self.t_slider.observe(self._on_threshold, names="value")

        # --- panels and readouts ---
        self.panels = {}
        for name in PANELS:
            w, h = (3 * POSTURE_SIZE, POSTURE_SIZE) if name == "posture" else (PANEL_W, PANEL_H)
            img = W.Image(format="png", layout=W.Layout(width=f"{w}px", height=f"{h}px"))
            img.add_class("bi-panel").add_class(f"bi-panel-{name}")
            if name in PIXELATED:
                img.add_class("bi-pixelated")
            self.panels[name] = img
        self.readouts = {}
        for name in READOUTS:
            r = W.HTML("")
            r.add_class("bi-readout").add_class(f"bi-readout-{name}")
            self.readouts[name] = r
        self.colour_bar = W.HTML("")
        self.colour_bar.add_class("bi-colour-bar")
        self.caption = W.Label("")
        self.caption.add_class("bi-caption")
        self.status = W.HTML("")
        self.status.add_class("bi-status")

        # --- sweep player and worst samples ---
        self.play_joint = W.Dropdown(
            options=list(arm.joint_names),
            value=arm.joint_names[0],
            description="sweep",
            style={"description_width": "50px"},
            layout=W.Layout(width="220px"),
        )
        self.play = W.Play(
            value=0,
            min=0,
            max=self.sweep_steps - 1,
            step=1,
            interval=300,
            description="play",
            tooltip="sweep the chosen joint from its current angle to the end of its range; stop keeps the posture",
        )
        self.play.add_class("bi-play")
        self.play.observe(self._on_play, names="value")
        self.play.observe(self._on_playing, names=PLAYING)
        self.play_joint.observe(self._on_play_joint, names="value")
        self.worst_button = W.Button(description="worst test sample", layout=W.Layout(width="180px"))
        self.worst_button.add_class("bi-worst")
        self.worst_button.on_click(self._on_worst)
        self.empty_button = W.Button(description="empty frames", layout=W.Layout(width="140px"))
        self.empty_button.add_class("bi-empty")
        self.empty_button.on_click(self._on_empty)

        # --- the two-joint map ---
        joints = list(arm.joint_names)
        small = {"description_width": "50px"}
        self.map_x = W.Dropdown(
            options=joints, value=map_joints[0], description="x", style=small, layout=W.Layout(width="200px")
        )
        self.map_y = W.Dropdown(
            options=joints, value=map_joints[1], description="y", style=small, layout=W.Layout(width="200px")
        )
        quantities = list(MAP_QUANTITIES) if explorer.truth_source.kind == "scene" else [MAP_QUANTITIES[0]]
        self.map_quantity = W.Dropdown(
            options=quantities,
            value=quantities[0],
            description="colour",
            style=small,
            layout=W.Layout(width="220px"),
        )
        self.map_quantity.add_class("bi-map-colour")
        self.map_button = W.Button(
            description="update map",
            tooltip="compute the map for the chosen joints and colour, at the current posture (a few seconds)",
            layout=W.Layout(width="120px"),
        )
        self.map_button.add_class("bi-update-map")
        self.map_button.on_click(lambda _: self.compute_map())
        # a map takes seconds: it is recomputed only when asked for
        for d in (self.map_x, self.map_y, self.map_quantity):
            d.observe(lambda _: self._map_stale(), names="value")
        n = self.map_steps
        self.cells = [
            [self._cell(r, c) for c in range(n)] for r in range(n)
        ]  # r: row on screen, 0 at the top
        self.grid = W.GridBox(
            [b for row in self.cells for b in row],
            layout=W.Layout(grid_template_columns=f"repeat({n}, 18px)", grid_gap="1px", width=f"{19 * n}px"),
        )
        self.grid.add_class("bi-map")
        self.map_axes = W.HTML("")
        self.map_legend = W.HTML("")
        self.map_legend.add_class("bi-map-legend")

        self.root = self._layout()
        self.root.add_class("bi-explorer")
        self.empty_button.disabled = not explorer.empty_frames
        self.empty_button.tooltip = (
            f"the {explorer.empty_frames} test postures where the arm covers less than "
            f"{percent(MIN_ARM_SHARE, 0)} of the image, emptiest first: a few pixels decide their mask match"
            if explorer.empty_frames
            else "no test sample with the arm (almost) out of view, or no arm shares in the test scores"
        )
        if explorer.test_scores is None:
            self.worst_button.disabled = True
            self.worst_button.tooltip = "no per-sample test scores for this model"
            self.readouts["worst"].value = "(no per-sample test scores for this model)"
        else:
            self.readouts[
                "worst"
            ].value = f"jumps to the test postures of lowest mask match, worst first ({self._pool()})"
            self.worst_button.tooltip = "the test postures where the network's mask matches the truth least"
        self.refresh()
        self.compute_map()

    # --- layout --------------------------------------------------------------------------------
    def _titled(self, name):
        W = self.W
        title = W.HTML(
            f"<div class='bi-title'>{html.escape(PANELS[name])}</div>",
            layout=W.Layout(width=self.panels[name].layout.width),
        )
        return W.VBox([title, self.panels[name]])

    def _layout(self):
        W = self.W

        def section(text):
            return W.HTML(f"<div class='bi-section'>{html.escape(text)}</div>")

        legend = "".join(
            f"<span class='bi-swatch' style='background:{c}'></span>{html.escape(name)}"
            for c, name in zip(draw.agreement_colours_hex(), AGREEMENT)
        )
        controls = W.VBox(
            [
                *self.joint_rows.values(),
                self.t_slider,
                self.readouts["nearest"],
                W.HBox([self.play_joint, self.play]),
                W.HBox([self.worst_button, self.empty_button]),
                self.readouts["worst"],
            ],
            layout=W.Layout(width="460px"),
        )
        top = W.HBox(
            [controls, W.VBox([self._titled("posture"), _legend(POSTURE_LEGEND, "bi-posture-legend")])]
        )
        network = W.HBox(
            [
                self._titled("image"),
                W.HBox([self._titled("error"), self.colour_bar]),
                self._titled("mask"),
                self._titled("masked"),
            ]
        )
        network = W.VBox([network, _legend(MASK_LEGEND, "bi-mask-legend")])
        scores = W.VBox(
            [self.readouts["mask_match"], self.readouts["appearance_match"], self.readouts["body"]],
            layout=W.Layout(margin="24px 0 0 12px"),
        )
        truth = W.HBox([self._titled("render"), self._titled("true_mask"), self._titled("agreement"), scores])
        joint_map = W.VBox(
            [
                W.HBox([self.map_x, self.map_y, self.map_quantity, self.map_button]),
                W.HBox(
                    [
                        self.grid,
                        W.VBox(
                            [self.map_legend, self.map_axes, self.readouts["map_note"]],
                            layout=W.Layout(margin="0 0 0 12px", width="520px"),
                        ),
                    ]
                ),
            ]
        )
        return W.VBox(
            [
                W.HTML(CSS),
                section("the posture (radians; each joint within its babbling range)"),
                top,
                section("what the network predicts from the motor state alone"),
                network,
                section("the truth: the simulator's render of the same posture"),
                self.readouts["truth_note"],
                truth,
                W.HTML(f"<div>{legend}</div>"),
                section("two joints at once: click a cell to go there"),
                joint_map,
                self.caption,
                self.status,
            ]
        )

    def _cell(self, r: int, c: int):
        W = self.W
        b = W.Button(
            description=NO_MARK, layout=W.Layout(width="18px", height="18px", padding="0px", margin="0px")
        )
        b.add_class("bi-cell")
        b.add_class(f"bi-cell-{r}-{c}")
        b.on_click(lambda _, r=r, c=c: self._on_cell(r, c))
        return b

    # --- drawing -------------------------------------------------------------------------------
    def refresh(self) -> None:
        """Redraw every panel and readout for the explorer's posture and T."""
        t0, wall0 = time.perf_counter(), time.time()
        ex = self.ex
        ex.timings.pop("predict", None)
        ex.timings.pop("truth", None)
        try:
            v = ex.views()
            images = {"image": v["image"], "error": ex.error_map(), "mask": v["mask"], "masked": v["masked"]}
            tr, sc = ex.truth(), ex.scores()
            if tr is not None:
                images.update(
                    render=tr.image, true_mask=tr.mask, agreement=draw.agreement_image(ex.agreement())
                )
            images["posture"] = ex.posture_image(POSTURE_SIZE)
            pngs = {name: draw.png(a) for name, a in images.items()}
            if tr is None:
                blank = draw.png(_blank())
                pngs.update({name: blank for name in TRUTH_PANELS})
            texts = self._readout_texts(tr, sc)
            bar = self._colour_bar_html()
            caption = ex.caption()
            error = None
        except Exception as e:  # shown in the status line: a callback's traceback would go unseen
            error = f"{type(e).__name__}: {e}"
        compute = time.perf_counter() - t0
        if error is not None:
            self.status.value = f"<span class='bi-note'>update failed: {html.escape(error)}</span>"
            return
        for name, data in pngs.items():
            self.panels[name].value = data
        for name, text in texts.items():
            self.readouts[name].value = text
        self.colour_bar.value = bar
        self.caption.value = caption
        self._draw_marker()
        self.count += 1
        parts = [f"{1000 * ex.timings[k]:.0f} ms {k}" for k in ("predict", "truth") if k in ex.timings]
        ex.timings["refresh"] = compute
        self.status.value = (
            f"<span class='bi-update' data-count='{self.count}' data-joints='{len(self.sliders)}' "
            f"data-kernel-start='{1000 * wall0:.1f}' "
            f"data-kernel-end='{1000 * time.time():.1f}'>update {self.count}</span>: "
            f"{1000 * compute:.0f} ms in the kernel" + (f" ({', '.join(parts)})" if parts else "")
        )
        release_memory()  # after the status line: the page does not wait for it

    def _readout_texts(self, tr, sc) -> dict:
        ex = self.ex
        out = {}
        if sc is not None:
            out["mask_match"] = f"<b>mask match</b> (IoU) {_score('mask_match', sc['mask_match'])}"
            out["appearance_match"] = (
                f"<b>appearance match</b> {_score('appearance_match', sc['appearance_match'])}"
            )
            out["body"] = (
                f"body: {percent(sc['true_fraction'])} of the image is arm, {percent(sc['pred_fraction'])} of components predicted"
            )
        else:
            out["mask_match"] = "<b>mask match</b> <span class='bi-value'>(no truth)</span>"
            out["appearance_match"] = "<b>appearance match</b> <span class='bi-value'>(no truth)</span>"
            out["body"] = f"body: {percent(ex.body_fraction())} of components predicted"
        note = ex.truth_note()
        out["truth_note"] = f"<span class='bi-note'>{html.escape(note)}</span>" if note else ""
        nearest = ex.nearest_training()
        if nearest is None:
            out["nearest"] = "nearest training posture: (training postures not known for this model)"
        else:
            d, i = nearest
            np_ = ex.nearest_posture
            out["nearest"] = (
                f"nearest training posture: <b class='bi-value'>{d:.3f} rad</b> away (#{i} of {len(np_.postures)}; "
                f"a random posture's is typically {np_.typical:.3f} rad, lesson 01)"
            )
        return out

    def _colour_bar_html(self) -> str:
        vmax, t = self.ex.error_vmax, self.ex.threshold
        ticks = "".join(
            f"<div style='position:absolute;left:22px;bottom:{100 * v / vmax:.1f}%;transform:translateY(50%);font-size:10px'>{v:g}</div>"
            for v in np.linspace(0, vmax, 4)
        )
        pos = min(t / vmax, 1.0) * 100
        label = f"T = {t:.3f}" + (" ↑" if t > vmax else "")
        marker = (
            f"<div class='bi-t-marker' style='position:absolute;left:-3px;width:22px;bottom:{pos:.1f}%;height:0;"
            f"border-top:2px solid #d63a2f'></div>"
            f"<div style='position:absolute;left:22px;bottom:{pos:.1f}%;transform:translateY(50%);font-size:10px;"
            f"color:#d63a2f;font-weight:bold;background:white;white-space:nowrap'>{label}</div>"
        )
        return (
            f"<div style='margin:18px 8px 0 4px;position:relative;width:70px;height:{PANEL_H}px'>"
            f"<div style='position:absolute;left:0;top:0;width:16px;height:100%;background:{draw.gradient_css()};"
            f"border:1px solid #888'></div>{ticks}{marker}</div>"
        )

    # --- the map -------------------------------------------------------------------------------
    def compute_map(self) -> None:
        """Recompute the two-joint map at the current posture (its two joints from the dropdowns)."""
        x, y, q = self.map_x.value, self.map_y.value, self.map_quantity.value
        if x == y:
            self.readouts["map_note"].value = "<span class='bi-note'>choose two different joints</span>"
            return
        self.readouts["map_note"].value = "computing the map…"
        t = time.perf_counter()
        try:
            self.ex.compute_map(x, y, self.map_steps, q)
        except ValueError as e:
            self.readouts["map_note"].value = f"<span class='bi-note'>{html.escape(str(e))}</span>"
            return
        self._map_seconds = time.perf_counter() - t
        self.draw_map()
        release_memory()  # a map's arrays: 30 MiB freed but kept otherwise

    def draw_map(self) -> None:
        jm = self.ex.joint_map
        if jm is None:
            return
        vmax = 1.0 if jm.quantity == "mask match" else max(float(jm.values.max()), 1e-6)
        n_rows = len(jm.y_values)
        colours = draw.colourise(jm.values, vmax)
        out = jm.out_of_view
        self._marks = {}
        for row in range(n_rows):
            for col in range(len(jm.x_values)):
                screen = (n_rows - 1 - row, col)
                b = self.cells[screen[0]][screen[1]]
                rgb = colours[row, col]
                gone = out is not None and bool(out[row, col])
                self._marks[screen] = OUT_MARK if gone else NO_MARK
                with b.hold_sync():
                    b.style.button_color = draw.hex_colour(rgb)
                    b.style.text_color = "black" if rgb @ (0.299, 0.587, 0.114) > 140 else "white"
                    b.description = MARK if screen == self._marker else self._marks[screen]
                    b.tooltip = (
                        f"{jm.x_joint} = {jm.x_values[col]:+.2f}, {jm.y_joint} = {jm.y_values[row]:+.2f} rad: "
                        f"{jm.quantity} {percent(jm.values[row, col])}"
                        + (
                            f" (× the arm covers under {percent(MIN_ARM_SHARE, 0)} of the image here: "
                            "a few pixels decide this score)"
                            if gone
                            else ""
                        )
                    )
        note = (
            f"<div>× the arm is (almost) out of view there (under {percent(MIN_ARM_SHARE, 0)} of the image): "
            "a few pixels decide its mask match</div>"
            if out is not None
            else "<div>(the mask-match map also marks where the arm is out of view)</div>"
        )
        self.map_legend.value = (
            f"<div>colour: {html.escape(jm.quantity)} at T = {jm.threshold:.3f}, "
            f"<span style='display:inline-block;width:120px;height:10px;vertical-align:middle;"
            f"background:{draw.gradient_css(direction='to right')}'></span> 0 to {percent(vmax)}</div>{note}"
        )
        held = ", ".join(
            f"{n} = {jm.held[j]:+.2f}"
            for j, n in enumerate(self.arm.joint_names)
            if n not in (jm.x_joint, jm.y_joint)
        )
        (xl, xh), (yl, yh) = (
            self.arm.joint_ranges[self.arm.joint_names.index(n)] for n in (jm.x_joint, jm.y_joint)
        )
        self.map_axes.value = (
            f"<div>x: {jm.x_joint} from {xl:+.2f} (left) to {xh:+.2f} rad (right)<br>"
            f"y: {jm.y_joint} from {yl:+.2f} (bottom) to {yh:+.2f} rad (top)<br>"
            f"held: {held} rad; ● the current posture</div>"
        )
        self._draw_marker()

    def _draw_marker(self) -> None:
        jm = self.ex.joint_map
        if jm is None:
            return
        row, col = jm.cell_of(self.ex.motor)
        cell = (len(jm.y_values) - 1 - row, col)
        if cell != self._marker:
            if self._marker is not None:
                self.cells[self._marker[0]][self._marker[1]].description = self._marks.get(
                    self._marker, NO_MARK
                )
            self.cells[cell[0]][cell[1]].description = MARK
            self._marker = cell
        stale = not jm.is_for(self.ex.motor)
        note = (
            "<span class='bi-note'>the held joints have moved since this map was made: press “update map”</span>"
            if stale
            else f"map of {len(jm.x_values)} x {len(jm.y_values)} postures"
        )
        if self.readouts["map_note"].value != note:
            self.readouts["map_note"].value = note

    def marked_cells(self) -> list[tuple[int, int]]:
        """(row on screen, column) of the map cells that show the current-posture marker."""
        return [
            (r, c) for r, row in enumerate(self.cells) for c, b in enumerate(row) if b.description == MARK
        ]

    # --- events --------------------------------------------------------------------------------
    def sync(self) -> None:
        """After the explorer's posture was set from code: move the sliders (quietly), redraw once."""
        self._quiet = True
        try:
            for name, value in self.ex.joints.items():
                s = self.sliders[name]
                if abs(s.value - value) > 1e-12:
                    s.value = value
        finally:
            self._quiet = False
        self.refresh()

    def sync_threshold(self) -> None:
        self._quiet = True
        try:
            if abs(self.t_slider.value - self.ex.threshold) > 1e-12:
                self.t_slider.value = self.ex.threshold
        finally:
            self._quiet = False
        self.refresh()
        self.draw_map()

    def _on_joint(self, change) -> None:
        # Within half a step of the posture: the browser snapping a value set from code (a test
        # sample's angle) to the slider's step, not a student's change.
        if (
            self._quiet
            or abs(change["new"] - self.ex.joints[change["owner"].description]) <= 0.5 * change["owner"].step
        ):
            return
        motor = self.ex.motor.copy()
        motor[self.arm.joint_names.index(change["owner"].description)] = change["new"]
        self.ex.motor = self.arm.check_motor(motor)[0].copy()
        self.refresh()

    def _on_threshold(self, change) -> None:
        if self._quiet or abs(change["new"] - self.ex.threshold) <= 0.5 * self.t_slider.step:
            return
        self.ex.set_threshold(change["new"])

    def _show_entry(self, name: str) -> None:
        """The entry box follows its slider (a drag, a sweep, a jump to a test sample)."""
        self._entry_quiet = True
        try:
            self.entries[name].value = f"{self.sliders[name].value:.2f}"
        finally:
            self._entry_quiet = False

    def _on_entry(self, name: str, change) -> None:
        if self._entry_quiet:
            return
        try:
            value = parse_angle(change["new"], name, self.arm)
        except ValueError as e:
            self.entry_errors[name].value = f"<span class='bi-note'>{html.escape(str(e))}</span>"
            self._show_entry(name)  # the posture is kept, and so is the box's text
            return
        self.entry_errors[name].value = ""
        self.sliders[name].value = value
        self._show_entry(name)

    def _on_playing(self, change) -> None:
        """Play starts from the chosen joint's current angle (the sweep step nearest to it)."""
        if not change["new"]:
            return
        joint = self.play_joint.value
        steps = sweep_values(joint, self.sweep_steps, self.arm)
        self._quiet = True
        try:
            self.play.value = int(np.argmin(np.abs(steps - self.ex.joints[joint])))
        finally:
            self._quiet = False

    def _map_stale(self) -> None:
        self.readouts["map_note"].value = (
            "<span class='bi-note'>the joints or the colour changed: press “update map” to draw the new map "
            "(the map shown is still the old one)</span>"
        )

    def _on_play(self, change) -> None:
        # Only while playing: the stop button's return to the first step must not move the arm.
        if self._quiet or not getattr(self.play, PLAYING):
            return
        joint = self.play_joint.value
        self.ex.set_joint(joint, float(sweep_values(joint, self.sweep_steps, self.arm)[change["new"]]))

    def _on_play_joint(self, change) -> None:
        self._quiet = True
        try:
            setattr(self.play, PLAYING, False)
            self.play.value = 0
        finally:
            self._quiet = False

    def _on_worst(self, _button=None) -> None:
        i, value = self.ex.go_to_worst()
        rank = self.ex.worst_rank
        nth = "the worst" if rank == 0 else f"number {rank + 1} from the worst"
        self.readouts["worst"].value = (
            f"test sample #{i}, {nth} {self._pool()}: mask match {percent(value)} on the test set. "
            "Click again for the next."
        )

    def _on_empty(self, _button=None) -> None:
        i, value, share = self.ex.go_to_empty()
        self.readouts["worst"].value = (
            f"test sample #{i}, one of the {self.ex.empty_frames} empty frames: the arm covers "
            f"{percent(share)} of the image, so a few pixels decide its mask match "
            f"({percent(value)} on the test set); “worst test sample” leaves these out. Click again for the next."
        )

    def _pool(self) -> str:
        """Which test samples "worst" ranks, in words."""
        n, by_share = self.ex.worst_pool
        if by_share:
            return f"of the {n} test samples where the arm covers at least {percent(MIN_ARM_SHARE, 0)} of the image"
        return f"of {n} test samples"

    def _on_cell(self, r: int, c: int) -> None:
        jm = self.ex.joint_map
        self.ex.go_to_cell(len(jm.y_values) - 1 - r, c)
