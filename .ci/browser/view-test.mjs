// The live view in a real browser: runs `fps scenario FILE --web 127.0.0.1:0`, opens the
// page in Debian's chromium (headless, through playwright-core's DevTools driver) and
// checks what a person watching would check — every FPU drawn, the injected collision
// turning two FPUs red and showing in the event log, the FPS state line changing after
// the datum — then an observation (`fps observe`, the whole grid, as fast as possible):
// "planning…" shown while the virtual clock stands still, and an event for it; no more
// FPUs counted moving than have targets. In both runs, at 1400×900: "connecting…" before
// the socket opens, the verdict fully on screen at the end, the event log scrolled to its
// end, no request answered 404 (or any error). Saves screenshots and prints the frame
// rate the page received.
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
const VIEWPORT = { width: 1400, height: 900 };

function fail(why) {
  console.error(`browser test FAILED: ${why}`);
  process.exitCode = 1;
  throw new Error(why);
}

// `fps ARGS --web 127.0.0.1:0`: where its view is, its exit and its standard output.
async function start(args) {
  const run = spawn(fps, [...args, "--web", "127.0.0.1:0"], { stdio: ["ignore", "pipe", "pipe"] });
  const res = { stdout: "" };
  run.stdout.on("data", (d) => { res.stdout += d; });
  res.exited = new Promise((resolve) => run.on("exit", (code) => resolve(code)));
  res.url = await new Promise((resolve, reject) => {
    let err = "";
    run.stderr.on("data", (d) => {
      err += d;
      const m = err.match(/live view at (http:\/\/\S+)/);
      if (m) resolve(m[1]);
    });
    run.on("exit", (code) => reject(new Error(`fps exited (${code}) before serving: ${err}`)));
  });
  console.log(`${args.slice(0, 2).join(" ")}: view at ${res.url}`);
  return res;
}

// A page that records every response the server gives it; failing ones fail the test.
async function newPage(browser, what) {
  const page = await browser.newPage();
  page.on("pageerror", (e) => fail(`${what}: page error: ${e.message}`));
  page.responses = [];
  page.on("response", (r) => page.responses.push({ status: r.status(), url: r.url() }));
  page.on("requestfailed", (r) => page.responses.push({ status: "failed", url: r.url() }));
  return page;
}

function waiter(page) {
  return (what, fn, arg) => page.waitForFunction(fn, arg, { timeout: TIMEOUT, polling: 50 })
    .catch(() => fail(`timed out waiting for ${what}`));
}

// Before the socket opens the page says "connecting…": a second tab whose WebSocket is
// held (never reaches the server, so the run does not start for it).
async function checkConnecting(browser, url, shot) {
  const page = await newPage(browser, "connecting");
  await page.routeWebSocket(/\/ws$/, () => new Promise(() => {}));
  await page.goto(url);
  await page.waitForFunction(() => document.readyState === "complete" && window.fpsView);
  await page.screenshot({ path: shot });
  const status = await page.locator("#status").textContent();
  if (status !== "connecting…") fail(`before the socket opened the status read "${status}", not "connecting…"`);
  await page.close();
  console.log(`before the socket opens: "${status}" (${shot})`);
}

// What a person sees at the end: the verdict whole, inside the window and not covered,
// and the event log scrolled to its end.
async function checkEnd(page, what) {
  const v = await page.evaluate(() => {
    const b = document.getElementById("banner"), r = b.getBoundingClientRect();
    const log = document.getElementById("log"), lr = log.getBoundingClientRect();
    const last = log.lastElementChild.getBoundingClientRect();
    const hit = document.elementFromPoint(r.x + r.width / 2, r.y + r.height / 2);
    return {
      text: b.textContent, hidden: b.hidden, verdict: window.fpsView.verdict,
      box: { left: r.left, top: r.top, right: r.right, bottom: r.bottom },
      clipped: b.scrollWidth > b.clientWidth || b.scrollHeight > b.clientHeight,
      covered: !(hit && b.contains(hit)),
      viewport: { width: window.innerWidth, height: window.innerHeight },
      logAtEnd: log.scrollTop + log.clientHeight >= log.scrollHeight - 4,
      lastRowShown: last.bottom <= lr.bottom + 1 && last.top >= lr.top - 1,
      lastRow: log.lastElementChild.textContent,
    };
  });
  const { box, viewport } = v;
  if (v.hidden || !v.verdict || v.text !== v.verdict) fail(`${what}: no verdict shown (${JSON.stringify(v)})`);
  if (box.left < 0 || box.top < 0 || box.right > viewport.width || box.bottom > viewport.height)
    fail(`${what}: the verdict is not inside the ${viewport.width}×${viewport.height} window: ${JSON.stringify(box)}`);
  if (v.clipped || v.covered) fail(`${what}: the verdict is ${v.clipped ? "clipped" : "covered"}`);
  if (!v.logAtEnd || !v.lastRowShown) fail(`${what}: the event log is not scrolled to its end (last row "${v.lastRow}")`);
  console.log(`${what}: verdict "${v.text}" inside the window at ${JSON.stringify(box)}; log at its end ("${v.lastRow}")`);
}

// The log follows its end only while the reader leaves it there: scrolled up (the mouse
// wheel over it) it stays put as lines arrive, scrolled back down it follows again. (The
// run is over by now: the lines are handed to the page's own log function.)
async function checkLogFollows(page) {
  const log = page.locator("#log");
  const add = (n) => page.evaluate((n) => logEntries(Array.from({ length: n }, (_, i) =>
    [99 + i / 1000, "run", `test line ${i}: a line long enough to wrap in the panel, and it keeps its time column`, 1])), n);
  const where = () => page.evaluate(() => {
    const b = document.getElementById("log");
    return { top: b.scrollTop, end: b.scrollTop + b.clientHeight >= b.scrollHeight - 4 };
  });
  await add(40);
  if (!(await where()).end) fail("the log did not follow its end as lines arrived");
  const box = await log.boundingBox();
  await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
  await page.mouse.wheel(0, -400);
  await page.waitForTimeout(300);
  const up = await where();
  await add(20);
  const still = await where();
  if (up.end || still.top !== up.top) fail(`scrolled up to read, the log moved from ${up.top} to ${still.top}`);
  await page.mouse.wheel(0, 100_000);
  await page.waitForTimeout(300);
  await add(20);
  if (!(await where()).end) fail("scrolled back to its end, the log did not follow again");
  console.log(`log: follows its end, stays at ${up.top} px while scrolled up, follows again at the end`);
}

function checkResponses(page, what) {
  const bad = page.responses.filter((r) => r.status === "failed" || r.status >= 400);
  if (bad.length) fail(`${what}: ${bad.map((r) => `${r.status} ${r.url}`).join(", ")}`);
  console.log(`${what}: ${page.responses.length} responses, none failed: ${page.responses.map((r) => `${r.status} ${new URL(r.url).pathname}`).join(", ")}`);
}

const { browser, close } = await openChromium(VIEWPORT);
try {
  // 1. The scenario: every FPU, the collision, the FPS state line, the frame rate.
  const run = await start(["scenario", scenario]);
  await checkConnecting(browser, run.url, join(out, "live-view-connecting.png"));
  const page = await newPage(browser, "scenario");
  const wait = waiter(page);
  await page.goto(`${run.url}?speed=${speed}`);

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

  // The injected collision: two FPUs red, and in the log. Half speed, picked in the page
  // as a person would to watch it: at 2× the two are red for only 0.6 s of wall time,
  // less than a screenshot may take on a busy machine.
  await page.selectOption("#speed", "0.5");
  await wait("the speed to change", () => window.fpsView.speed === 0.5);
  const red = await (await wait("two FPUs to turn red", () => {
    const c = window.fpsView.counts.collided || 0;
    return c >= 2 && c;
  })).jsonValue();
  await page.screenshot({ path: join(out, "live-view-collision.png") });
  if (red !== 2) fail(`${red} FPUs red at the collision, expected 2`);
  await wait("the contact in the event log", () =>
    window.fpsView.log.some((e) => e.kind === "contact") && window.fpsView.log.some((e) => e.kind === "err" && /Collision/.test(e.text)));
  const lines = await page.evaluate(() => window.fpsView.log.filter((e) => e.kind === "contact" || e.kind === "err").map((e) => e.text));
  console.log(`collision: 2 FPUs red; log: ${lines.slice(0, 3).join(" | ")}`);

  // The run's end.
  await wait("the end of the run", () => window.fpsView.ended);
  clearInterval(sampler);
  await page.waitForTimeout(300); // the last log lines
  await page.screenshot({ path: join(out, "live-view-end.png") });
  await checkEnd(page, "scenario");
  await checkLogFollows(page);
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
  checkResponses(page, "scenario");
  await page.close();
  const code = await run.exited;
  process.stdout.write(run.stdout);
  if (code !== 0) fail(`fps scenario exited with ${code}`);

  // 2. An observation of the whole grid as fast as possible: planning shown, moving
  // counted only where something moves.
  const obs = await start(["observe", "--report", join(out, "observe-report")]);
  const op = await newPage(browser, "observation");
  const owait = waiter(op);
  await op.goto(`${obs.url}?speed=0`);
  await owait("planning to show", () => window.fpsView.phase !== null);
  // The banner's clock runs on while the virtual one stands still.
  const t0 = await op.locator("#banner").textContent();
  await op.waitForTimeout(700);
  const t1 = await op.locator("#banner").textContent();
  const status = await op.locator("#status").textContent();
  await op.screenshot({ path: join(out, "live-view-planning.png") });
  if (!/^planning and verification… \d+\.\d s$/.test(t0) || t0 === t1 || status !== "planning…")
    fail(`planning shows as "${t0}" then "${t1}" (status "${status}")`);
  console.log(`planning: the banner reads "${t0}", then "${t1}"; status "${status}"`);
  // The page links its icon (no request for /favicon.ico); a browser that asks anyway gets it.
  const icon = await op.request.get(new URL("/favicon.ico", obs.url).href);
  if (icon.status() !== 200 || !icon.headers()["content-type"].startsWith("image/"))
    fail(`/favicon.ico: ${icon.status()} ${icon.headers()["content-type"]}`);
  await owait("the move", () => (window.fpsView.counts.moving || 0) > 100);
  await op.waitForTimeout(1500);
  await op.screenshot({ path: join(out, "live-view-move.png") });
  await owait("the end of the observation", () => window.fpsView.ended);
  await op.waitForTimeout(300);
  await op.screenshot({ path: join(out, "live-view-observation-end.png") });
  await checkEnd(op, "observation");
  const o = await op.evaluate(() => window.fpsView);
  const planning = o.log.filter((e) => e.kind === "plan").map((e) => e.text);
  if (!planning.some((t) => /^planning and verification: the move of \d+ FPUs with targets/.test(t))
    || !planning.some((t) => /^planning and verification: done in \d+\.\d s$/.test(t)))
    fail(`no planning events in the log: ${JSON.stringify(planning)}`);
  console.log(`planning events: ${planning.join(" | ")}`);
  if (!(o.targets > 0) || o.maxMovingWithTargets > o.targets || o.maxMovingWithTargets < o.targets / 2)
    fail(`once the ${o.targets} targets were known, up to ${o.maxMovingWithTargets} FPUs were counted moving`);
  console.log(`moving: at most ${o.maxMovingWithTargets} FPUs at once, ${o.targets} with targets (of ${o.fpus})`);
  checkResponses(op, "observation");
  await op.close();
  const ocode = await obs.exited;
  process.stdout.write(obs.stdout);
  if (ocode !== 0) fail(`fps observe exited with ${ocode}`);
} finally {
  await close();
}
console.log(`browser test passed; screenshots in ${out}`);
