// Mouse interaction with the interactive report page in headless Chromium,
// through the DevTools protocol over --remote-debugging-pipe (Node's own
// modules only), on the first channel's spectrum, with H the first shaft's
// 1X in Hz: harmonic cursor at H from the URL; drag from H/14 to 5.7 H
// (zoom); shift+drag left by a quarter of the width (pan); double-click
// (reset); click at 3 H (harmonic cursor); sideband mode, click at 2 H
// (centre) and alt+click at 3 H (spacing).
// Last, the log-amplitude switch (plots redrawn: canvases counted).
// Usage: node interactive_mouse.mjs PAGE.html PROFILE_DIR H [SHOT.png]
// (SHOT.png: a screenshot of the viewport at the end, to look at)
// Prints one JSON line: the readout's marker frequencies after each step
// and the plot's width (px) and frequency range (Hz); the caller
// (tests/report_browser.rs) checks them.
import { spawn } from "node:child_process";

const [page, profile, hzArg, shot] = process.argv.slice(2);
const H = parseFloat(hzArg);
const chr = spawn(
  "chromium",
  [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--host-resolver-rules=MAP * ~NOTFOUND",
    "--remote-debugging-pipe",
    `--user-data-dir=${profile}`,
    "--window-size=1400,1000",
    "about:blank",
  ],
  { stdio: ["ignore", "ignore", "ignore", "pipe", "pipe"] },
);
const timer = setTimeout(() => {
  console.error("timed out");
  chr.kill();
  process.exit(2);
}, 60000);
let next = 0;
const pending = new Map();
let buf = "";
chr.stdio[4].on("data", (d) => {
  buf += d;
  let i;
  while ((i = buf.indexOf("\0")) >= 0) {
    const m = JSON.parse(buf.slice(0, i));
    buf = buf.slice(i + 1);
    if (m.id && pending.has(m.id)) {
      pending.get(m.id)(m);
      pending.delete(m.id);
    }
  }
});
function send(method, params = {}, sessionId) {
  return new Promise((resolve, reject) => {
    const id = ++next;
    pending.set(id, (m) => (m.error ? reject(new Error(method + ": " + JSON.stringify(m.error))) : resolve(m.result)));
    chr.stdio[3].write(JSON.stringify({ id, method, params, sessionId }) + "\0");
  });
}
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

const { targetId } = await send("Target.createTarget", { url: "about:blank" });
const { sessionId } = await send("Target.attachToTarget", { targetId, flatten: true });
const S = (m, p) => send(m, p, sessionId);
async function evaluate(expr) {
  const r = await S("Runtime.evaluate", { expression: expr, returnByValue: true });
  if (r.exceptionDetails) throw new Error(expr + ": " + JSON.stringify(r.exceptionDetails));
  return r.result.value;
}
await S("Page.navigate", { url: "file://" + page + "#harmonic=" + H });
for (let k = 0; k < 100; k++) {
  await sleep(100);
  try {
    if ((await evaluate("document.getElementById('status').dataset.ready")) === "1") break;
  } catch (e) {}
}
// The first spectrum in view; its plot area and frequency range.
const [left, top, width, height, fmax] = await evaluate(`(() => {
  const o = document.querySelector('#spec-0 .u-over');
  o.scrollIntoView({block: 'center'});
  const r = o.getBoundingClientRect();
  const x = JSON.parse(document.getElementById('report-data').textContent).channels[0].spec.x;
  return [r.left, r.top, r.width, r.height, x[x.length - 1]];
})()`);
const px = (f) => left + (f / fmax) * width;
const y = top + height / 2;
const rows = () =>
  evaluate(`Array.from(document.querySelectorAll('#ro-0 tr[data-k]')).map(r => +r.dataset.f)`);
const caption = () => evaluate(`document.querySelector('#ro-0 caption').textContent`);
async function mouse(type, x, opts = {}) {
  await S("Input.dispatchMouseEvent", { type, x, y, button: "left", clickCount: 1, ...opts });
}
async function drag(x0, x1, modifiers = 0) {
  await mouse("mousePressed", x0, { modifiers, buttons: 1 });
  for (let k = 1; k <= 8; k++) await mouse("mouseMoved", x0 + ((x1 - x0) * k) / 8, { modifiers, buttons: 1 });
  await mouse("mouseReleased", x1, { modifiers });
  await sleep(200);
}
const out = { fmax, width };
out.initial = await rows();
await drag(px(H / 14), px(5.7 * H)); // zoom
out.zoomed = await rows();
await drag(left + width / 2, left + width / 4, 8); // shift+drag: pan right by a quarter
out.panned = await rows();
for (const clickCount of [1, 2]) {
  await mouse("mousePressed", left + width / 2, { clickCount });
  await mouse("mouseReleased", left + width / 2, { clickCount });
}
await sleep(200);
out.reset = await rows();
await mouse("mouseMoved", px(3 * H));
await mouse("mousePressed", px(3 * H));
await mouse("mouseReleased", px(3 * H));
await sleep(200);
out.clickedRows = await rows();
// Sideband mode: a click places the centre, alt+click the spacing.
await evaluate(`document.querySelector('input[name=mode][value=sideband]').click()`);
for (const [f, modifiers] of [[2 * H, 0], [3 * H, 1]]) {
  await mouse("mouseMoved", px(f), { modifiers });
  await mouse("mousePressed", px(f), { modifiers });
  await mouse("mouseReleased", px(f), { modifiers });
  await sleep(200);
}
out.sidebandRows = await rows();
await evaluate(`document.getElementById('logy').click()`);
await sleep(200);
out.logCanvases = await evaluate(`document.querySelectorAll('canvas').length`);
out.logSidebandRows = await rows();
out.error = await evaluate(`document.getElementById('status').dataset.error || null`);
if (shot) {
  const { data } = await S("Page.captureScreenshot", { format: "png" });
  (await import("node:fs")).writeFileSync(shot, Buffer.from(data, "base64"));
}
console.log(JSON.stringify(out));
clearTimeout(timer);
await send("Browser.close").catch(() => {});
chr.kill();
