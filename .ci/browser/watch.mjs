// Watches a running `--web` view in headless chromium like a person would and reports
// what the page received: frames per second each second (and while most FPUs moved),
// the most FPUs of each colour, and a screenshot taken when the run's virtual time reaches
// SHOT_AT_S seconds (a picture of the move for the README). Used for the figures in the
// README; the CI check is view-test.mjs.
//
// usage: node watch.mjs URL SCREENSHOT.png SHOT_AT_S
import { openChromium } from "./chromium.mjs";

const [url, shot, at] = process.argv.slice(2);
if (!url || !shot || !at) {
  console.error("usage: node watch.mjs URL SCREENSHOT.png SHOT_AT_S");
  process.exit(2);
}
const { browser, close } = await openChromium({
  width: Number(process.env.WIDTH || 1400),
  height: Number(process.env.HEIGHT || 860),
});
try {
  const page = await browser.newPage();
  await page.goto(url);
  const perSecond = [];
  let shotTaken = false;
  // The screenshot when the virtual clock gets there (checked often; the rest each second).
  page.waitForFunction((t) => window.fpsView.time >= t, Number(at), { timeout: 0, polling: 20 })
    .then(() => page.screenshot({ path: shot }))
    .then(() => { shotTaken = true; })
    .catch(() => {});
  for (;;) {
    await page.waitForTimeout(1000);
    const v = await page.evaluate(() => ({ rate: window.fpsView.rate, counts: window.fpsView.counts,
      fpus: window.fpsView.fpus, ended: window.fpsView.ended, frames: window.fpsView.frames }));
    perSecond.push({ rate: v.rate, moving: v.counts.moving || 0 });
    if (v.ended) {
      const moving = perSecond.filter((s) => s.moving > v.fpus / 2).map((s) => s.rate).sort((a, b) => a - b);
      const maxCounts = await page.evaluate(() => window.fpsView.maxCounts);
      console.log(JSON.stringify({
        frames: v.frames, seconds: perSecond.length,
        rates_while_most_moved: moving,
        median_while_most_moved: moving[Math.floor(moving.length / 2)] ?? null,
        max_counts: maxCounts, screenshot: shotTaken ? shot : null,
      }));
      break;
    }
  }
} finally {
  await close();
}
