#!/usr/bin/env node
// Compile syntaxes/stl-spec.tmLanguage.yaml to the JSON grammar VS Code loads.
// `node scripts/build-grammar.js --check` exits 1 when the committed JSON is out of date.
"use strict";
const fs = require("fs");
const path = require("path");
const yaml = require("js-yaml");

const dir = path.join(__dirname, "..", "syntaxes");
const source = path.join(dir, "stl-spec.tmLanguage.yaml");
const target = path.join(dir, "stl-spec.tmLanguage.json");
const grammar = yaml.load(fs.readFileSync(source, "utf8"));
const text = JSON.stringify(grammar, null, 2) + "\n";
if (process.argv.includes("--check")) {
  const current = fs.existsSync(target) ? fs.readFileSync(target, "utf8") : "";
  if (current !== text) {
    console.error(`${path.relative(process.cwd(), target)} is out of date: run npm run grammar`);
    process.exit(1);
  }
  console.log("grammar JSON is up to date");
} else {
  fs.writeFileSync(target, text);
  console.log(`wrote ${path.relative(process.cwd(), target)}`);
}
