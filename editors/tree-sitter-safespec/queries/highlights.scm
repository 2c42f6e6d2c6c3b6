; Highlights for safespec (Neovim / Helix / Zed capture names).

(comment) @comment
(string) @string
(number) @number
(boolean) @boolean
(no_change) @constant.builtin
(atom) @constant.builtin
(type) @type.builtin

[
  "spec" "const" "formula" "state" "action" "param" "delta" "label" "reward" "unsafe" "goal"
  "safe" "critical" "init" "theta" "noise" "unit"
] @keyword

[
  "transitions" "dynamics" "simulate" "ensemble" "classifier" "search" "policy" "objective"
  "start" "verify" "shield" "under"
] @keyword

["if" "then" "else"] @keyword.conditional

[
  "in" "tabular" "minimize" "maximize" "return" "horizon" "discount" "grid" "corners" "latin"
  "sobol" "verdict" "all" "sound" "fraction" "perturb" "radius" "observation_noise" "seed"
  "heldout" "fn" "bound" "kind" "require" "F" "U"
] @keyword

["Pmax" "Pmin" "Rmax" "Rmin"] @function.builtin

(header name: (identifier) @module)
(const_declaration name: (identifier) @constant)
(formula_declaration name: (identifier) @function)
(state_declaration name: (identifier) @variable)
(param_declaration name: (identifier) @variable.parameter)
(action_declaration name: (identifier) @variable)
(enum_value) @constant
(property name: (identifier) @label)
(call function: (identifier) @function.call)
(primed) @variable
(setting key: (identifier) @property)
(simulate scene: (identifier) @module)
(identifier) @variable

[
  "=" "==" "!=" "<=" ">=" "<" ">" "+" "-" "*" "/" "^" "&" "|" "!" "=>" "->"
] @operator

["(" ")" "[" "]" "{" "}"] @punctuation.bracket
["," ";" ":"] @punctuation.delimiter
