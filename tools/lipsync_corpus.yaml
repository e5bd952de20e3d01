# The lip-sync benchmark's sentences (tools/bench_lipsync.py). Each entry: text, and
# optionally voice (espeak voice, default en-us), rate (words a minute, default 170),
# quick: true (part of --quick). Together they cover every English phoneme class:
# bilabials, labiodentals, dentals, alveolars, postalveolars, velars, /r/ /l/ /w/ /j/ /h/,
# every vowel and diphthong; numbers, questions, long words, utterances that open on a
# consonant, fast speech (rates 230 and 260), and Ukrainian.
sentences:
  # bilabials and labiodentals
  - {text: "Peter Piper picked a peck of pickled peppers.", quick: true}
  - {text: "Bob bought my big blue map, maybe."}
  - {text: "Five vivid violets fell from the van."}
  - {text: "My mother made marmalade every Monday morning."}
  - {text: "Please buy a pound of plums before five."}
  - {text: "The puppy barked at the postman in the pouring rain."}
  # dentals and sibilants
  - {text: "Think about those three things.", quick: true}
  - {text: "Their father thought that the weather was fine."}
  - {text: "She sells sea shells by the sea shore."}
  - {text: "Six slippery snails slid slowly seaward."}
  - {text: "Judge the cheap cheese and the fresh juice."}
  - {text: "The measure of pleasure is a treasure."}
  # velars, liquids, glides, /h/
  - {text: "Kate could go get the green cake quickly."}
  - {text: "Red lorry, yellow lorry, rolling along the road."}
  - {text: "We will walk with Will when the weather is warm."}
  - {text: "Hello, how have you been? Happy holidays!", quick: true}
  - {text: "Yes, your young yak yawned all year."}
  - {text: "Lily laughed loudly at the little lamb."}
  # vowels and diphthongs, rounding
  - {text: "How now, brown cow? Our tower is about to fall.", quick: true}
  - {text: "Go slowly over the old stone road, Joe."}
  - {text: "The boy enjoys the noisy toy in the moist soil."}
  - {text: "Who knew the blue moon would soothe you?"}
  - {text: "I like to ride my bike at night by the light of the sky."}
  - {text: "They may stay and play all day in May."}
  - {text: "Father calls the dog across the hot lawn."}
  - {text: "See the keen bee feed in the green field."}
  - {text: "Put the book on the wooden hook, could you?"}
  - {text: "Who knew the blue moon would move?"}
  - {text: "Food, shoes and blue soup."}
  # utterances that open on a consonant
  - {text: "Go home, Joe."}
  - {text: "Is it raining in Boston today?"}
  # numbers
  - {text: "The train leaves at 7:45 from platform 12.", quick: true}
  - {text: "In 1999 there were 365 days and 52 weeks."}
  - {text: "Call 555 0199 and ask for room 408."}
  - {text: "It costs 3 dollars and 50 cents, or 2 for 6."}
  # questions
  - {text: "Where are you going, and why are you in such a hurry?"}
  - {text: "Would you like some more tea, or shall we go?"}
  - {text: "What do you think of my new shoes?"}
  - {text: "Is it true that whales can sing?"}
  # long words
  - {text: "Extraordinary circumstances require unconventional responsibilities."}
  - {text: "Internationalization and telecommunications infrastructure."}
  - {text: "The pharmaceutical representative was remarkably enthusiastic."}
  # fast speech (230 words a minute)
  - {text: "Peter Piper picked a peck of pickled peppers.", rate: 230, quick: true}
  - {text: "My brother Bob moved five big boxes of vivid paintings from the basement.", rate: 230}
  - {text: "Think about those three things before we move on.", rate: 230}
  - {text: "How now brown cow, we were wondering what would work.", rate: 230}
  - {text: "Good morning everybody, it is wonderful to see so many familiar faces.", rate: 230}
  # fast speech (260 words a minute)
  - {text: "Peter Piper picked a peck of pickled peppers.", rate: 260}
  - {text: "My brother Bob moved five big boxes of vivid paintings from the basement.", rate: 260}
  - {text: "Think about those three things before we move on.", rate: 260}
  - {text: "How now brown cow, we were wondering what would work.", rate: 260}
  - {text: "Good morning everybody, it is wonderful to see so many familiar faces.", rate: 260}
  # Ukrainian (espeak voice uk)
  - {text: "Доброго ранку всім.", voice: uk, quick: true}
  - {text: "Мій брат переніс п'ять великих коробок.", voice: uk}
  - {text: "Чудово бачити так багато знайомих облич.", voice: uk}
  - {text: "Мама мила раму, а тато пив воду.", voice: uk}
  - {text: "Вода в озері була тепла і прозора.", voice: uk}
  - {text: "Хто ходить в гори, той бачить хмари.", voice: uk}
  - {text: "Будь ласка, передайте мені хліб.", voice: uk}
  - {text: "Фотограф фотографував фонтан у парку.", voice: uk}
  - {text: "Сьогодні чудова погода, правда?", voice: uk}
  - {text: "Щасливої дороги, до побачення!", voice: uk}
