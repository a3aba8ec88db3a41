-- A numeric loop: two series summed term by term in one counted loop.
local basel, leibniz, sign = 0.0, 0.0, 1.0
for i = 1, 12000000 do
  basel = basel + 1 / (i * i)
  leibniz = leibniz + sign / (2 * i - 1)
  sign = -sign
end
print(string.format("%.17g %.17g", basel, 4 * leibniz))
