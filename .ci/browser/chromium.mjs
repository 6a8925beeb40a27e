// Debian's chromium, headless, with a fresh profile each run, and the flags this
// machine's closed network needs (no background connections, no QUIC, no updates).
import { mkdtempSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { chromium } from "playwright-core";

// Opens the browser at `viewport`; `close()` ends it and removes its profile.
export async function openChromium(viewport) {
  const profile = mkdtempSync(join(tmpdir(), "fps-chromium-"));
  // playwright passes the profile as --user-data-dir.
  const browser = await chromium.launchPersistentContext(profile, {
    executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
    args: ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
      "--disable-background-networking", "--disable-component-update", "--disable-sync"],
    headless: true,
    viewport,
  });
  return {
    browser,
    close: async () => {
      await browser.close();
      rmSync(profile, { recursive: true, force: true });
    },
  };
}
