# TextMate grammar for stlc's .stl files (Signal Temporal Logic specifications).
#
# Authored here in YAML; `npm run grammar` (scripts/build-grammar.js) compiles it to
# stl-spec.tmLanguage.json, which VS Code loads and which is committed so that the extension
# and the tests work without a build. Keep it in step with stlc/syntax/stl.lark: the test
# tests/lsp/test_grammar.py checks that every keyword of the grammar gets a scope here.
$schema: https://raw.githubusercontent.com/martinring/tmlanguage/master/tmlanguage.json
name: STL spec
scopeName: source.stl-spec
fileTypes: [stl]
patterns:
  - include: "#comments"
  - include: "#declarations"
  - include: "#expressions"

repository:
  comments:
    patterns:
      - name: comment.block.stl-spec
        begin: /\*
        end: \*/
        beginCaptures: { "0": { name: punctuation.definition.comment.begin.stl-spec } }
        endCaptures: { "0": { name: punctuation.definition.comment.end.stl-spec } }
      - name: comment.line.double-slash.stl-spec
        begin: //
        end: $
        beginCaptures: { "0": { name: punctuation.definition.comment.stl-spec } }
      - name: comment.line.number-sign.stl-spec
        begin: "#"
        end: $
        beginCaptures: { "0": { name: punctuation.definition.comment.stl-spec } }

  declarations:
    patterns:
      - comment: "system NAME"
        match: \b(system)\s+([A-Za-z_][A-Za-z0-9_]*)
        captures:
          "1": { name: keyword.declaration.system.stl-spec }
          "2": { name: entity.name.type.system.stl-spec }
      - comment: "spec NAME, assume NAME"
        match: \b(spec|assume)\s+([A-Za-z_][A-Za-z0-9_]*)
        captures:
          "1": { name: keyword.declaration.spec.stl-spec }
          "2": { name: entity.name.function.spec.stl-spec }
      - comment: "check NAME (named after the spec it checks)"
        match: \b(check)\s+([A-Za-z_][A-Za-z0-9_]*)
        captures:
          "1": { name: keyword.declaration.check.stl-spec }
          "2": { name: entity.name.function.check.stl-spec }
      - comment: "param NAME: constants"
        match: \b(param)\s+([A-Za-z_][A-Za-z0-9_]*)
        captures:
          "1": { name: keyword.declaration.param.stl-spec }
          "2": { name: variable.other.constant.stl-spec }
      - comment: "signal, state, input, let NAME"
        match: \b(signal|state|input|let)\s+([A-Za-z_][A-Za-z0-9_]*)
        captures:
          "1": { name: keyword.declaration.variable.stl-spec }
          "2": { name: variable.other.declaration.stl-spec }
      - comment: "type NAME = enum { ... }"
        match: \b(type)\s+([A-Za-z_][A-Za-z0-9_]*)
        captures:
          "1": { name: keyword.declaration.type.stl-spec }
          "2": { name: entity.name.type.enum.stl-spec }
      - comment: "bound INPUT { ... } in a check"
        match: \b(bound)\s+([A-Za-z_][A-Za-z0-9_]*)
        captures:
          "1": { name: keyword.declaration.bound.stl-spec }
          "2": { name: variable.other.input.stl-spec }
      - comment: "dynamics discrete(dt) / continuous(dt)"
        match: \b(dynamics)\s+([A-Za-z_][A-Za-z0-9_]*)
        captures:
          "1": { name: keyword.declaration.dynamics.stl-spec }
          "2": { name: support.type.dynamics.stl-spec }
      - name: keyword.control.import.stl-spec
        match: \b(import|from)(?![\w'])
      - name: keyword.declaration.stl-spec
        match: \b(system|spec|assume|check|param|signal|state|input|let|type|bound|dynamics|control|init|data|falsifier)(?![\w'])
      - name: keyword.other.stl-spec
        match: \b(on|assuming|for|extern|der|regions|split|enum)(?![\w'])

  expressions:
    patterns:
      - include: "#comments"
      - include: "#strings"
      - include: "#interval"
      - include: "#temporal"
      - include: "#logical"
      - include: "#keywords"
      - include: "#constants"
      - include: "#numbers"
      - include: "#types"
      - include: "#calls"
      - include: "#primed"
      - include: "#operators"
      - include: "#names"
      - include: "#punctuation"

  strings:
    name: string.quoted.double.stl-spec
    begin: '"'
    end: '"|$'
    beginCaptures: { "0": { name: punctuation.definition.string.begin.stl-spec } }
    endCaptures: { "0": { name: punctuation.definition.string.end.stl-spec } }
    patterns:
      - name: constant.character.escape.stl-spec
        comment: only \" and \\ are escapes; any other backslash is kept as it is
        match: \\[\\"]

  interval:
    comment: >-
      A temporal operator followed by a bracket with a comma or colon inside: the bracket is
      its interval (the lexer's INTERVAL terminal). Bounds are numbers with optional time
      units, params or inf. An interval may span lines: a bracket whose line ends before its
      comma, or before its closing bracket after the comma, opens one too.
    name: meta.interval.stl-spec
    begin: (?:\b(always|alw|eventually|ev|historically|once|until|release|since|G|F|H|O|U|R|S)|([□◇■◆]))\s*(\[)(?=[^\[\]\n,:]*[,:][^\[\]\n]*(?:\]|$)|[^\[\]\n,:]*$)
    end: \]
    beginCaptures:
      "1": { name: keyword.operator.temporal.stl-spec }
      "2": { name: keyword.operator.temporal.unicode.stl-spec }
      "3": { name: punctuation.section.interval.begin.stl-spec }
    endCaptures: { "0": { name: punctuation.section.interval.end.stl-spec } }
    patterns:
      - include: "#comments"
      - include: "#numbers"
      - include: "#constants"
      - name: punctuation.separator.interval.stl-spec
        match: "[,:]"
      - include: "#names"

  temporal:
    patterns:
      - comment: "temporal operators, keyword first"
        name: keyword.operator.temporal.stl-spec
        match: \b(always|alw|eventually|ev|next|historically|once|prev|until|release|since)(?![\w'])
      - comment: "single-letter aliases: operators only right before an interval or a call"
        name: keyword.operator.temporal.alias.stl-spec
        match: \b(G|F|X|H|O|Y|U|R|S)(?=\s*[\[(])
      - name: keyword.operator.temporal.unicode.stl-spec
        match: "[□◇◯■◆]"

  logical:
    patterns:
      - name: keyword.operator.logical.stl-spec
        match: \b(and|or|not|xor|implies|iff)(?![\w'])
      - name: keyword.operator.logical.symbol.stl-spec
        match: <->|->|=>|&&|\|\||!(?!=)|&|\||[¬∧∨→⇒↔⇔⊕]

  keywords:
    patterns:
      - name: keyword.control.conditional.stl-spec
        match: \b(if|then|else)(?![\w'])
      - name: keyword.operator.in.stl-spec
        match: \bin(?![\w'])
      - include: "#declarations"

  constants:
    patterns:
      - name: constant.language.boolean.stl-spec
        match: \b(true|false)(?![\w'])
      - name: constant.language.infinity.stl-spec
        match: \binf(?![\w'])|∞

  numbers:
    patterns:
      - comment: "a number, optionally with a time unit: 500 ms, 10 s, 1.5e-3"
        match: (?<![\w.])((?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)(?:\s*(ms|us|µs|s|min|h)(?![\w']))?
        captures:
          "1": { name: constant.numeric.stl-spec }
          "2": { name: keyword.other.unit.stl-spec }

  types:
    patterns:
      - name: support.type.primitive.stl-spec
        match: \b(real|bool|int|vec[0-9]+)(?![\w'])

  calls:
    patterns:
      - comment: "functions the language defines"
        match: \b(abs|sqrt|exp|log|sin|cos|tan|tanh|atan|atan2|sigmoid|floor|ceil|sign|min|max|norm|sat|clip|dot|kron|monomials|interp1|interp2|box|ball)\s*(?=\()
        captures:
          "1": { name: support.function.builtin.stl-spec }
      - comment: "other calls: optimizers, dynamics kinds, user functions"
        match: \b([A-Za-z_][A-Za-z0-9_]*)\s*(?=\()
        captures:
          "1": { name: entity.name.function.call.stl-spec }

  primed:
    comment: "x' the next-sample value of a state, in discrete dynamics"
    match: \b([A-Za-z_][A-Za-z0-9_]*)(')
    captures:
      "1": { name: variable.other.state.stl-spec }
      "2": { name: keyword.operator.prime.stl-spec }

  operators:
    patterns:
      - name: keyword.operator.comparison.stl-spec
        match: <=|>=|==|!=|<|>|[≤≥≠]
      - name: keyword.operator.arithmetic.stl-spec
        match: \*\*|[-+*/]
      - name: keyword.operator.assignment.stl-spec
        match: "="

  names:
    patterns:
      - name: variable.other.component.stl-spec
        match: (?<=\.)[A-Za-z_][A-Za-z0-9_]*
      - name: variable.other.stl-spec
        match: \b[A-Za-z_][A-Za-z0-9_]*

  punctuation:
    patterns:
      - name: punctuation.separator.comma.stl-spec
        match: ","
      - name: punctuation.separator.colon.stl-spec
        match: ":"
      - name: punctuation.accessor.stl-spec
        match: \.
      - name: punctuation.section.block.begin.stl-spec
        match: "{"
      - name: punctuation.section.block.end.stl-spec
        match: "}"
      - name: punctuation.section.parens.begin.stl-spec
        match: \(
      - name: punctuation.section.parens.end.stl-spec
        match: \)
      - name: punctuation.section.brackets.begin.stl-spec
        match: \[
      - name: punctuation.section.brackets.end.stl-spec
        match: \]
