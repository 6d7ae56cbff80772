#!/usr/bin/env node
// Grammar snapshot tests over the repository's specs/ and systems/ and tests/snapshots/keywords.stl.
//
// The sources are copied into a temporary folder beside their committed snapshots
// (tests/snapshots/<path>.snap) and vscode-tmgrammar-snap compares the tokenization with them.
// `node scripts/snap.js --update` rewrites the snapshots (review the diff before committing).
// A source without a snapshot fails in check mode, so that no file goes untested.
"use strict";
const fs = require("fs");
const os = require("os");
const path = require("path");
const { spawnSync } = require("child_process");

const ext = path.join(__dirname, "..");
const repo = path.join(ext, "..", "..");
const snapshots = path.join(ext, "tests", "snapshots");
const update = process.argv.includes("--update");

function stlFiles(dir, rel = "") {
  const out = [];
  if (!fs.existsSync(dir)) return out;
  for (const entry of fs.readdirSync(dir, { withFileTypes: true }).sort((a, b) => a.name.localeCompare(b.name))) {
    const sub = path.join(rel, entry.name);
    // SPEC.check/ and SPEC.falsify/ are stlc's outputs (git-ignored), not sources: a user who
    // ran the README's `stlc check specs/robots.stl` before the tests must not fail them
    if (entry.isDirectory() && /\.(check|falsify)$/.test(entry.name)) continue;
    if (entry.isDirectory()) out.push(...stlFiles(path.join(dir, entry.name), sub));
    else if (entry.name.endsWith(".stl")) out.push(sub);
  }
  return out;
}

const sources = [
  ...stlFiles(path.join(repo, "specs"), "specs").map((rel) => [path.join(repo, rel), rel]),
  ...stlFiles(path.join(repo, "systems"), "systems").map((rel) => [path.join(repo, rel), rel]),
  [path.join(snapshots, "keywords.stl"), "keywords.stl"],
];
const tmp = fs.mkdtempSync(path.join(os.tmpdir(), "stl-snap-"));
const missing = [];
for (const [file, rel] of sources) {
  const target = path.join(tmp, rel);
  fs.mkdirSync(path.dirname(target), { recursive: true });
  fs.copyFileSync(file, target);
  const snap = path.join(snapshots, rel + ".snap");
  if (fs.existsSync(snap)) fs.copyFileSync(snap, target + ".snap");
  else missing.push(rel);
}
if (missing.length && !update) {
  console.error(`no snapshot for: ${missing.join(", ")}\nrun: npm run snap:update (in editors/vscode) and review the new files`);
  process.exit(1);
}
const tool = path.join(ext, "node_modules", ".bin", "vscode-tmgrammar-snap");
const args = ["-s", "source.stl-spec", "-g", path.join(ext, "syntaxes", "stl-spec.tmLanguage.json")];
if (update) args.push("--updateSnapshot");
args.push(path.join(tmp, "**", "*.stl"));
const run = spawnSync(tool, args, { stdio: "inherit", cwd: ext });
if (update && run.status === 0) {
  for (const [, rel] of sources) {
    const snap = path.join(snapshots, rel + ".snap");
    fs.mkdirSync(path.dirname(snap), { recursive: true });
    fs.copyFileSync(path.join(tmp, rel + ".snap"), snap);
  }
  console.log(`updated ${sources.length} snapshots in ${path.relative(process.cwd(), snapshots)}`);
}
fs.rmSync(tmp, { recursive: true, force: true });
process.exit(run.status === null ? 1 : run.status);
