/**
 * Tree-sitter grammar for safespec specs (`.safe`), for Neovim, Helix, Zed and friends.
 * It follows lang/src/grammar.pest (the language's one parser, which decides what a spec
 * means); this grammar is for highlighting and structure only.
 */
const PREC = { implies: 1, or: 2, and: 3, not: 4, cmp: 5, add: 6, mul: 7, neg: 8, pow: 9 };

const commaSep1 = (rule) => seq(rule, repeat(seq(',', rule)));
const sep = (rule) => repeat(seq(rule, optional(choice(';', ','))));

module.exports = grammar({
  name: 'safespec',
  extras: ($) => [/\s/, $.comment],
  word: ($) => $.identifier,
  conflicts: ($) => [[$.state_declaration], [$.boolean, $._updates]],

  rules: {
    source_file: ($) => seq(optional('\uFEFF'), $.header, repeat(seq($._item, optional(';')))),
    header: ($) => seq('spec', field('name', $.identifier)),

    _item: ($) =>
      choice(
        $.const_declaration, $.formula_declaration, $.state_declaration, $.action_declaration,
        $.param_declaration, $.delta_declaration, $.transitions, $.dynamics, $.simulate,
        $.reward_declaration, $.unsafe_declaration, $.goal_declaration, $.label_declaration,
        $.region_declaration, $.ensemble, $.classifier, $.search, $.policy, $.objective, $.start,
        $.init_declaration, $.shield, $.verify_under_shield, $.verify,
      ),

    comment: (_) => token(choice(seq('//', /[^\n]*/), seq('/*', /[^*]*\*+([^/*][^*]*\*+)*/, '/'))),
    identifier: (_) => /[A-Za-z_][A-Za-z0-9_]*/,
    primed: ($) => seq(field('name', $.identifier), token.immediate("'")),
    number: (_) => /\d+(\.\d+)?([eE][+-]?\d+)?/,
    string: (_) => /"[^"\n]*"/,
    boolean: (_) => choice('true', 'false'),

    const_declaration: ($) =>
      seq('const', field('name', $.identifier), optional(seq(':', $.type)), '=', field('value', $._expression)),
    type: (_) => choice('int', 'real', 'bool'),
    formula_declaration: ($) => seq('formula', field('name', $.identifier), '=', field('value', $._expression)),
    state_declaration: ($) =>
      seq('state', field('name', $.identifier), ':', $._var_type, optional(seq('init', $._expression)), optional($.unit)),
    _var_type: ($) => choice(alias('bool', $.type), $.int_range, $.real_range, $.enum_type),
    int_range: ($) => seq(alias('int', $.type), 'in', '[', $._expression, ',', $._expression, ']'),
    real_range: ($) => seq(alias('real', $.type), 'in', '[', $._expression, ',', $._expression, ']'),
    enum_type: ($) => seq('{', commaSep1(alias($.identifier, $.enum_value)), optional(','), '}'),
    unit: ($) => seq('unit', $.string),
    action_declaration: ($) =>
      seq('action', choice(seq(field('name', $.identifier), ':', $.real_range, optional($.unit)), commaSep1(field('name', $.identifier)))),
    param_declaration: ($) =>
      seq('param', field('name', $.identifier), ':', $.real_range, optional(seq('true', $._expression)), optional($.unit)),
    delta_declaration: ($) => seq('delta', $._expression),

    transitions: ($) => seq('transitions', '{', repeat(seq($.command, optional(';'))), '}'),
    command: ($) => seq('[', optional(field('action', $.identifier)), ']', field('guard', $._expression), '->', $.branch, repeat(seq('+', $.branch))),
    branch: ($) => seq(optional(seq(field('probability', $._expression), ':')), $._updates),
    _updates: ($) => choice(alias('true', $.no_change), seq($.update, repeat(seq('&', $.update)))),
    update: ($) => seq('(', $.primed, '=', $._expression, ')'),

    dynamics: ($) => seq('dynamics', '{', sep($.assignment), '}'),
    assignment: ($) => seq($.primed, '=', $._expression),
    simulate: ($) => seq('simulate', field('scene', $.identifier), '{', sep($.setting), '}'),
    setting: ($) => seq(field('key', $.identifier), '=', field('value', $._expression)),

    reward_declaration: ($) =>
      seq('reward', optional(seq(field('name', $.identifier), ':')), choice($.reward_structure, $._expression)),
    reward_structure: ($) => seq('{', repeat(seq($.reward_item, optional(';'))), '}'),
    reward_item: ($) => seq(optional(seq('[', optional($.identifier), ']')), $._expression, ':', $._expression),
    unsafe_declaration: ($) => seq('unsafe', optional(seq(field('name', $.identifier), ':')), $._expression),
    goal_declaration: ($) => seq('goal', optional(seq(field('name', $.identifier), ':')), $._expression),
    label_declaration: ($) => seq('label', field('name', $.identifier), '=', $._expression),
    region_declaration: ($) => seq(choice('safe', 'critical'), field('name', $.identifier), ':', $._expression),
    init_declaration: ($) => seq('init', '{', $._expression, '}'),

    ensemble: ($) => seq('ensemble', '{', sep($._ensemble_item), '}'),
    _ensemble_item: ($) => choice($.verdict, $.perturb, $.observation_noise, $.seed, $.sample),
    sample: ($) => seq(field('param', $.identifier), ':', $.sampling),
    sampling: ($) => choice('corners', seq(choice('grid', 'latin', 'sobol'), $._expression)),
    verdict: ($) => seq('verdict', choice('all', 'sound', seq('fraction', '>=', $._expression))),
    perturb: ($) => seq('perturb', $._expression, 'radius', '{', sep($.setting), '}'),
    observation_noise: ($) => seq('observation_noise', $._expression),
    seed: ($) => seq('seed', $._expression),
    classifier: ($) => seq('classifier', $.settings),
    search: ($) => seq('search', $.settings),
    settings: ($) => seq('{', sep($.setting), '}'),

    policy: ($) => seq('policy', choice('tabular', seq('{', sep(choice($.theta, $.noise, $.setting)), '}'))),
    theta: ($) => prec.right(seq('theta', commaSep1($.setting))),
    noise: ($) => seq('noise', $.setting),
    objective: ($) =>
      seq('objective', choice('minimize', 'maximize'), choice(seq('return', optional(seq('horizon', $._expression)), optional(seq('discount', $._expression))), $._expression)),
    start: ($) => seq('start', '{', repeat(seq($.setting, optional(','))), '}'),

    shield: ($) => seq('shield', '{', sep(choice($.shield_bound, $.shield_kind, $.shield_require)), '}'),
    shield_bound: ($) => seq('bound', ':', $._expression),
    shield_kind: ($) => seq('kind', ':', $.identifier),
    shield_require: ($) => seq('require', $.property),
    verify_under_shield: ($) => seq('verify', 'under', 'shield', '{', repeat(seq($.property, optional(';'))), '}'),
    verify: ($) => seq('verify', '{', repeat(seq($.property, optional(';'))), '}'),
    property: ($) =>
      seq(optional(seq(field('name', $.identifier), ':')), choice($.probability_property, $.reward_property, $.heldout_property, $.policy_property)),
    probability_property: ($) => seq(choice('Pmax', 'Pmin'), '(', choice($.eventually, $.until), ')', $.comparison, $._expression),
    eventually: ($) => seq('F', optional(seq('<=', $._expression)), $._expression),
    until: ($) => seq($._expression, 'U', $._expression),
    reward_property: ($) =>
      seq(choice('Rmax', 'Rmin'), optional(seq('[', $.identifier, ']')), '(', 'F', $._expression, ')', $.comparison, $._expression),
    heldout_property: ($) => seq('heldout', 'fn', $.comparison, $._expression, optional(seq('grid', $._expression))),
    policy_property: ($) => seq('policy', 'safe', optional(seq('horizon', $._expression))),
    comparison: (_) => choice('<=', '>=', '<', '>', '=='),

    _expression: ($) => choice($.binary, $.unary, $._primary),
    _primary: ($) =>
      choice($.if, $.call, $.number, $.boolean, alias('unsafe', $.atom), alias('goal', $.atom), $.primed, $.identifier, $.parenthesized),
    parenthesized: ($) => seq('(', $._expression, ')'),
    if: ($) => seq('if', $._expression, 'then', $._expression, 'else', $._expression),
    call: ($) => seq(field('function', $.identifier), token.immediate('('), optional(commaSep1($._expression)), ')'),
    unary: ($) => choice(prec(PREC.neg, seq('-', $._expression)), prec(PREC.not, seq('!', $._expression))),
    binary: ($) =>
      choice(
        prec.right(PREC.implies, seq($._expression, '=>', $._expression)),
        prec.left(PREC.or, seq($._expression, '|', $._expression)),
        prec.left(PREC.and, seq($._expression, '&', $._expression)),
        ...['==', '!=', '<=', '>=', '<', '>'].map((op) => prec.left(PREC.cmp, seq($._expression, op, $._expression))),
        ...['+', '-'].map((op) => prec.left(PREC.add, seq($._expression, op, $._expression))),
        ...['*', '/'].map((op) => prec.left(PREC.mul, seq($._expression, op, $._expression))),
        prec.right(PREC.pow, seq($._expression, '^', $._expression)),
      ),
  },
});
