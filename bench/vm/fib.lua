-- Recursive Fibonacci: function calls and returns, two comparisons and additions a call.
local function fib(n)
  if n < 2 then return n end
  return fib(n - 1) + fib(n - 2)
end
local total = 0
for n = 26, 31 do total = total + fib(n) end
print(fib(31), total)
