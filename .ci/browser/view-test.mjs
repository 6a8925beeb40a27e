// The live view in a real browser: runs `fps scenario FILE --web 127.0.0.1:0`, opens the
// page in Debian's chromium (headless, through playwright-core's DevTools driver) and
// checks what a person watching would check — every FPU drawn, the injected collision
// turning two FPUs red and showing in the event log, the FPS state line changing after
// the datum — then saves screenshots and prints the frame rate the page received.
//
// usage: node view-test.mjs FPS_BINARY SCENARIO OUT_DIR [SPEED]
import { spawn } from "node:child_process";
import { mkdirSync } from "node:fs";
import { join } from "node:path";

import { openChromium } from "./chromium.mjs";

const [fps, scenario, out, speed = "2"] = process.argv.slice(2);
if (!fps || !scenario || !out) {
  console.error("usage: node view-test.mjs FPS_BINARY SCENARIO OUT_DIR [SPEED]");
  process.exit(2);
}
mkdirSync(out, { recursive: true });
const EXPECTED_FPUS = 1062;
const TIMEOUT = 180_000;

function fail(why) {
  console.error(`browser test FAILED: ${why}`);
  process.exitCode = 1;
  throw new Error(why);
}

// The scenario, its view on an ephemeral port.
const run = spawn(fps, ["scenario", scenario, "--web", "127.0.0.1:0"], { stdio: ["ignore", "pipe", "pipe"] });
let stdout = "";
run.stdout.on("data", (d) => { stdout += d; });
const exited = new Promise((resolve) => run.on("exit", (code) => resolve(code)));
const url = await new Promise((resolve, reject) => {
  let err = "";
  run.stderr.on("data", (d) => {
    err += d;
    const m = err.match(/live view at (http:\/\/\S+)/);
    if (m) resolve(m[1]);
  });
  run.on("exit", (code) => reject(new Error(`fps exited (${code}) before serving: ${err}`)));
});
console.log(`view at ${url}`);

const { browser, close } = await openChromium({ width: 1400, height: 860 });
try {
  const page = await browser.newPage();
  page.on("pageerror", (e) => fail(`page error: ${e.message}`));
  await page.goto(`${url}?speed=${speed}`);
  const wait = (what, fn, arg) => page.waitForFunction(fn, arg, { timeout: TIMEOUT, polling: 50 })
    .catch(() => fail(`timed out waiting for ${what}`));

  // Every FPU drawn.
  await wait("the canvas to draw every FPU", (n) => window.fpsView.drawn === n, EXPECTED_FPUS);
  const drawnAttr = await page.locator("#plane").getAttribute("data-drawn");
  if (Number(drawnAttr) !== EXPECTED_FPUS) fail(`canvas data-drawn ${drawnAttr}, expected ${EXPECTED_FPUS}`);
  console.log(`canvas shows ${drawnAttr} FPUs`);

  // Frame rate during the move of every FPU: sampled each second while most move.
  const rates = [];
  const sampler = setInterval(async () => {
    try {
      const v = await page.evaluate(() => ({ rate: window.fpsView.rate, moving: window.fpsView.counts.moving || 0 }));
      if (v.moving > EXPECTED_FPUS / 2) rates.push(v.rate);
    } catch { /* page closing */ }
  }, 1000);

  // The injected collision: two FPUs red, and in the log.
  await wait("two FPUs to turn red", () => (window.fpsView.counts.collided || 0) >= 2);
  await page.screenshot({ path: join(out, "live-view-collision.png") });
  const red = await page.evaluate(() => window.fpsView.counts.collided);
  if (red !== 2) fail(`${red} FPUs red at the collision, expected 2`);
  await wait("the contact in the event log", () =>
    window.fpsView.log.some((e) => e.kind === "contact") && window.fpsView.log.some((e) => e.kind === "err" && /Collision/.test(e.text)));
  const lines = await page.evaluate(() => window.fpsView.log.filter((e) => e.kind === "contact" || e.kind === "err").map((e) => e.text));
  console.log(`collision: 2 FPUs red; log: ${lines.slice(0, 3).join(" | ")}`);

  // The run's end.
  await wait("the end of the run", () => window.fpsView.ended);
  clearInterval(sampler);
  await page.screenshot({ path: join(out, "live-view-end.png") });
  const v = await page.evaluate(() => window.fpsView);
  const maxRed = v.maxCounts.collided || 0;
  if (maxRed !== 2) fail(`at most ${maxRed} FPUs were red during the run, expected exactly 2`);

  // The FPS state line: NOT INITIALISED before the datum, INITIALISED after it.
  const before = v.fpsLines.findIndex((l) => l.startsWith("NOT INITIALISED"));
  const after = v.fpsLines.findIndex((l, i) => i > before && l.startsWith("INITIALISED"));
  if (before < 0 || after < 0) fail(`FPS state line never went from NOT INITIALISED to INITIALISED: ${JSON.stringify(v.fpsLines)}`);
  console.log(`FPS state line: "${v.fpsLines[before]}" → "${v.fpsLines[after]}"`);

  rates.sort((a, b) => a - b);
  if (rates.length === 0) fail("no second with most FPUs moving was sampled");
  const median = rates[Math.floor(rates.length / 2)];
  console.log(`frames received per second while > half the FPUs moved: min ${rates[0]}, median ${median}, max ${rates[rates.length - 1]} (${rates.length} s sampled); ${v.frames} frames in all`);
  if (median < 10) fail(`median ${median} frames/s during the move, need >= 10`);
} finally {
  await close();
}
const code = await exited;
process.stdout.write(stdout);
if (code !== 0) fail(`fps scenario exited with ${code}`);
console.log(`browser test passed; screenshots in ${out}`);
