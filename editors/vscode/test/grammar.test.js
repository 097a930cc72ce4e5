// The TextMate grammar tokenised by VS Code's own engine (vscode-textmate with the
// Oniguruma regex library): the shipped warm-water spec, and the scope each construct gets.
// `npm test` in editors/vscode.
"use strict";

const assert = require("node:assert/strict");
const fs = require("node:fs");
const path = require("node:path");
const test = require("node:test");
const oniguruma = require("vscode-oniguruma");
const textmate = require("vscode-textmate");

const GRAMMAR = path.join(__dirname, "..", "syntaxes", "stl.tmLanguage.json");
const SPEC = path.join(__dirname, "..", "..", "..", "specs", "warm_water.stl");

async function loadGrammar() {
  const wasm = fs.readFileSync(path.join(path.dirname(require.resolve("vscode-oniguruma")), "onig.wasm"));
  await oniguruma.loadWASM(wasm.buffer.slice(wasm.byteOffset, wasm.byteOffset + wasm.byteLength));
  const registry = new textmate.Registry({
    onigLib: Promise.resolve({
      createOnigScanner: (patterns) => new oniguruma.OnigScanner(patterns),
      createOnigString: (s) => new oniguruma.OnigString(s),
    }),
    loadGrammar: async (scope) =>
      scope === "source.stl" ? textmate.parseRawGrammar(fs.readFileSync(GRAMMAR, "utf8"), GRAMMAR) : null,
  });
  return registry.loadGrammar("source.stl");
}

/** Every token of `text` as [line, text, innermost scope]. */
function tokenize(grammar, text) {
  const out = [];
  let stack = textmate.INITIAL;
  text.split("\n").forEach((line, i) => {
    const result = grammar.tokenizeLine(line, stack);
    for (const t of result.tokens) {
      const piece = line.slice(t.startIndex, t.endIndex);
      if (piece.trim() !== "") out.push([i, piece, t.scopes[t.scopes.length - 1]]);
    }
    stack = result.ruleStack;
  });
  return out;
}

/** The scope of the first token of line `line` whose text is `piece`. */
function scopeOf(tokens, line, piece) {
  const found = tokens.find(([l, p]) => l === line && p === piece);
  assert.ok(found, `a token \`${piece}\` on line ${line}`);
  return found[2];
}

test("the warm-water spec gets the scopes of its constructs", async () => {
  const grammar = await loadGrammar();
  const tokens = tokenize(grammar, fs.readFileSync(SPEC, "utf8"));
  const cases = [
    [1, "period", "storage.type.period.stl"],
    [1, "60", "constant.numeric.stl"],
    [1, "s", "entity.name.type.unit.stl"],
    [3, "input", "storage.type.signal.stl"],
    [3, "u", "variable.other.signal.declaration.stl"],
    [3, "kW", "entity.name.type.unit.stl"],
    [3, "in", "keyword.operator.word.stl"],
    [7, "param", "storage.type.value.stl"],
    [7, "t_start", "variable.other.constant.declaration.stl"],
    [10, "stlc:", "keyword.other.directive.stl"],
    [11, "off", "entity.name.function.stl"],
    [11, "&&", "keyword.operator.logical.stl"],
    [11, ">", "keyword.operator.comparison.stl"],
    [14, "always", "keyword.operator.temporal.stl"],
    [14, "end", "constant.language.end.stl"],
    [14, ">=", "keyword.operator.comparison.stl"],
    [14, "40", "constant.numeric.stl"],
    [14, "degC", "entity.name.type.unit.stl"],
    [15, "||", "keyword.operator.logical.stl"],
  ];
  for (const [line, piece, scope] of cases) {
    assert.equal(scopeOf(tokens, line, piece), scope, `\`${piece}\` on line ${line}`);
  }
  // A comment is one comment token to the end of its line.
  assert.match(scopeOf(tokens, 3, " heat-pump power (decision variable)"), /^comment\.line/);
});

test("a number before an infix keyword is not read with a unit", async () => {
  const grammar = await loadGrammar();
  const tokens = tokenize(grammar, "spec s = (u >= 3 and y <= 4);");
  assert.equal(scopeOf(tokens, 0, "3"), "constant.numeric.stl");
  assert.equal(scopeOf(tokens, 0, "and"), "keyword.operator.word.stl");
});
